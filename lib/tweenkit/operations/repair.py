"""The repairs every command makes to its input: the spec errors that have one right
repair, repaired, and what was repaired said.

:func:`tweenkit.pipelines.inputs.load_checked` reads the input and runs the document
rules on it; every finding at error severity must be of a kind in :data:`REPAIRABLE`,
which have one meaning, or the file is refused. The scene is then repaired here
(:func:`repair_scene`) and the repairs come back as data, one :class:`Repair` per
channel and kind, which :func:`repair_notes` sums to one line per kind:

* **non-unit rotation keys** (``ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION``)
  are divided by their length. LINEAR and STEP keys are already normalized
  by the reader (the curve a player shows); a CUBICSPLINE key's value *and
  both tangents* are divided by the value's length, so the curve near the
  key keeps its direction. Zero-length keys have no direction: not repairable.
* **missing min/max** and **byteStride on animation accessors**: the channel
  is written with new accessors, which always have min/max and no stride.

With ``force`` one more repair is made, which changes stored keys that are not
wrong: **hemisphere flips** (``TWEENKIT_ROTATION_HEMISPHERE_FLIP``, a
warning): each LINEAR or STEP rotation key takes the sign that puts it in the
previous key's hemisphere. The glTF curve (short-arc slerp, or a hold) is the
same rotation at every time; nlerp players stop spinning the long way.
CUBICSPLINE keys are left alone (flipping a key changes the Hermite curve).
Resampled channels are written without flips in any case.

With ``force`` the operations also repair **duplicate key times**
(``ACCESSOR_ANIMATION_INPUT_NON_INCREASING`` where a time *equals* the one
before it: Blender writes a jump as two keys at the same time). Players read
such a pair as a right-continuous jump: the curve runs into the earlier key's
value and the later key holds from that time on. :func:`untie` keeps that
curve with strictly increasing times: the first key of each run of equal
times moves one float32 step earlier (dropped when that step would collide
with the key before it or go below 0), the keys between the first and last
are dropped (no player shows them). The reader (:mod:`tweenkit.io.gltf.read`)
applies it to every track it reads, so ``inspect`` describes such a file; the
operations refuse it without ``force``. Times that go *down* stay refused.

Everything else (decreasing or negative times, count or format errors,
unresolved references, NaN, duplicate targets, …) has no single right
answer and is refused by ``load_checked``, ``force`` or not. USD inputs have no
document rules: nothing is repaired.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.errors import InputError
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track
from tweenkit.rules import UNIT_TOLERANCE

NON_UNIT = "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"
NO_BOUNDS = "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS"
BYTESTRIDE = "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE"
TIES = "ACCESSOR_ANIMATION_INPUT_NON_INCREASING"

FLIP = "TWEENKIT_ROTATION_HEMISPHERE_FLIP"

#: Error codes every command repairs, and how.
REPAIRABLE = {
    NON_UNIT: "rotation keys divided by their length (CUBICSPLINE: value and tangents)",
    NO_BOUNDS: "input accessor written anew, with min/max",
    BYTESTRIDE: "accessors written anew, tightly packed",
}

#: Error codes the operations repair only with ``force`` (the data is wrong, but players
#: agree on what it means), and how.
FORCE_REPAIRABLE = {
    TIES: "at a time given twice the later key holds from that time on",
}


def untie(times: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, int]:
    """``(times, keep, jumps)`` for key times (seconds, float64 values of float32 numbers,
    never decreasing): new strictly increasing times for the kept keys, the boolean mask of
    kept keys (None when ``times`` has no equal neighbours: nothing to do) and the number of
    runs of equal times (jumps) repaired. See the module docstring for the rule."""
    t = np.asarray(times, dtype=np.float64)
    same = t[1:] == t[:-1]
    if not same.any():
        return t, None, 0
    before = np.concatenate([[False], same])   # key k equals key k - 1
    after = np.concatenate([same, [False]])    # key k equals key k + 1
    first = after & ~before                    # the key the curve runs into
    keep = ~(before & after)                   # the middle of a run: never shown
    new = t.copy()
    k = np.flatnonzero(first)
    step = np.nextafter(t[k].astype(np.float32), np.float32(-np.inf)).astype(np.float64)
    prev = np.where(k > 0, t[np.maximum(k - 1, 0)], -np.inf)
    ok = (step >= 0) & (step > prev)
    new[k[ok]] = step[ok]
    keep[k[~ok]] = False
    return new[keep], keep, int(len(k))


@dataclass
class Repair:
    """One repair: the code it answers, where (JSON pointer), and a one-line message."""

    code: str
    pointer: str
    message: str
    count: int = 1  # keys repaired (non-unit, flips)
    accessors: frozenset = frozenset()  # accessor indices written anew (min/max, byteStride)

    def __str__(self) -> str:
        return self.message


#: One line per kind for :func:`repair_notes`: ``n`` things repaired in ``channels`` channels.
REPAIR_SUMMARY = {
    NON_UNIT: "repaired {n} non-unit rotation keys in {channels} channel(s) (divided by their length)",
    NO_BOUNDS: "repaired {n} animation input accessors without min/max (written with min/max)",
    BYTESTRIDE: "repaired {n} animation accessors with byteStride (written tightly packed)",
    TIES: "repaired {n} duplicate key times in {channels} channel(s) (the later key holds from that time on)",
    FLIP: "unflipped {n} rotation keys in {channels} channel(s) into their predecessor's hemisphere "
          "(the same rotations)",
}


def repair_notes(repairs) -> list[str]:
    """One line per kind of repair, with counts, in :data:`REPAIR_SUMMARY`'s order; the
    per-channel :class:`Repair` messages say where."""
    out = []
    for code, text in REPAIR_SUMMARY.items():
        mine = [r for r in repairs if r.code == code]
        if mine:
            accessors = frozenset().union(*(r.accessors for r in mine))
            n = len(accessors) if accessors else sum(r.count for r in mine)  # accessors shared by samplers once
            out.append(text.format(n=n, channels=len({r.pointer for r in mine})))
    return out


def _sampler_refs(findings, code: str, raw: dict) -> dict[tuple[int, int], frozenset]:
    """(animation, sampler) pairs named by findings of ``code`` (pointers
    /animations/a/samplers/s[/input|/output]), with the accessors they name (both of the
    sampler's when the pointer names the sampler)."""
    out: dict[tuple[int, int], frozenset] = {}
    for f in findings:
        parts = f.pointer.split("/")
        if f.code == code and len(parts) >= 5 and parts[1] == "animations" and parts[3] == "samplers":
            try:
                a, s = int(parts[2]), int(parts[4])
                sampler = raw["animations"][a]["samplers"][s]
            except (ValueError, LookupError, TypeError):
                continue
            keys = [parts[5]] if len(parts) > 5 and parts[5] in ("input", "output") else ["input", "output"]
            named = frozenset(sampler[k] for k in keys if isinstance(sampler.get(k), int))
            out[(a, s)] = out.get((a, s), frozenset()) | named
    return out


def repair_scene(scene, findings=(), *, flips: bool = False):
    """``(repaired scene, repairs)``: see the module docstring (``flips``: unflip hemisphere
    flips too). glTF scenes only; others come back unchanged. Every repaired channel gets
    a new Track (so a writer writes it anew, even in an animation that is not resampled)."""
    if scene.format != "gltf":
        return scene, []
    doc = scene.document
    rewrite = {code: _sampler_refs(findings, code, doc.raw) for code in (NO_BOUNDS, BYTESTRIDE)}
    repairs: list[Repair] = []
    animations = []
    for anim in scene.animations:
        channels = []
        for ch in anim.channels:
            track, notes = _repair_track(ch, doc, flips)
            s = ch.track.meta.get("sampler")
            for code, part, what in ((NO_BOUNDS, "/input", "written with min/max"),
                                     (BYTESTRIDE, "", "written without byteStride")):
                if (anim.index, s) in rewrite[code]:
                    accessors = rewrite[code][(anim.index, s)]
                    notes.append((code, f"/animations/{anim.index}/samplers/{s}{part}", what,
                                  {"accessors": accessors}))
            if notes and track is ch.track:
                track = _copy(ch.track)
            subject = f"{anim.label} / {scene.node_name(ch.node)} {ch.path}"
            for code, pointer, what, counts in notes:
                repairs.append(Repair(code, pointer, f"{scene.path}: {pointer}: {subject}: {what}", **counts))
            channels.append(ch.with_track(track) if track is not ch.track else ch)
        animations.append(anim.with_channels(channels))
    if not repairs:
        return scene, []
    return scene.replace_animations(animations), repairs


def _copy(tr: Track, values=None, ins=None, outs=None) -> Track:
    return Track(tr.times.copy(), tr.values.copy() if values is None else values, tr.interpolation, tr.rotation,
                 None if tr.in_tangents is None else (tr.in_tangents.copy() if ins is None else ins),
                 None if tr.out_tangents is None else (tr.out_tangents.copy() if outs is None else outs),
                 meta=dict(tr.meta))


def _raw_key_lengths(tr: Track, doc) -> np.ndarray | None:
    """Lengths of the rotation keys as stored (the reader normalizes LINEAR/STEP keys)."""
    out = tr.meta.get("output")
    try:
        raw = doc.accessor(out, where=f"/accessors/{out}")
    except (InputError, AttributeError, TypeError):
        return None
    if raw.shape[1] != 4:
        return None
    if tr.interpolation == "CUBICSPLINE":
        raw = raw[1::3]
    if len(raw) != tr.keys:
        return None
    return np.sqrt(np.einsum("ij,ij->i", raw, raw))


def _repair_track(ch, doc, flips: bool):
    """(track, [(code, pointer, what, counts)]) for one channel's rotation repairs (``counts``: the
    :class:`Repair` fields it sets, ``count`` or ``accessors``)."""
    tr = ch.track
    notes = []
    ties = tr.meta.get("ties", 0)
    if ties:
        s = tr.meta.get("sampler")
        anim_pointer = ch.where.rsplit("/channels/", 1)[0] if "/channels/" in ch.where else ""
        in_pointer = f"{anim_pointer}/samplers/{s}/input" if anim_pointer and s is not None else ch.where
        notes.append((TIES, in_pointer, f"{ties} jump(s) written as two keys at one time: the later key "
                                        "holds from that time on", {"count": ties}))
    if ch.path != "rotation" or type(tr) is not Track:
        return tr, notes
    s = tr.meta.get("sampler")
    anim_pointer = ch.where.rsplit("/channels/", 1)[0] if "/channels/" in ch.where else ""
    out_pointer = f"{anim_pointer}/samplers/{s}/output" if anim_pointer and s is not None else ch.where
    err = tr.meta.get("max_norm_error") or 0.0
    new = tr
    if err > UNIT_TOLERANCE:
        lengths = _raw_key_lengths(tr, doc)
        n = int(np.sum(np.abs(lengths - 1.0) > UNIT_TOLERANCE)) if lengths is not None else None
        if tr.interpolation == "CUBICSPLINE":
            norms = np.linalg.norm(tr.values, axis=1)[:, None]
            new = _copy(tr, tr.values / norms, tr.in_tangents / norms, tr.out_tangents / norms)
            how = "value and tangents divided by the value's length"
        else:
            new = _copy(tr)  # the reader already divided each key by its length
            how = "divided by their length"
        count = f"{n} non-unit key(s)" if n is not None else "non-unit keys"
        notes.append((NON_UNIT, out_pointer, f"normalized {count} ({how}; largest |‖q‖ − 1| was {err:.4g})",
                      {"count": n if n is not None else 1}))
    if flips and new.interpolation in ("LINEAR", "STEP") and new.keys >= 2:
        d = np.einsum("ij,ij->i", new.values[1:], new.values[:-1])
        if np.any(d < 0):
            values = Q.unflip(new.values)
            flipped = int(np.sum(np.any(values != new.values, axis=1)))
            new = _copy(new if new is not tr else tr, values)
            notes.append((FLIP, out_pointer, f"unflipped {flipped} key(s) into their predecessor's hemisphere "
                                             f"({int(np.sum(d < 0))} flip(s); the same rotations)",
                      {"count": flipped}))
    return new, notes
