"""Before a resample: refuse a file with spec errors, or (``force``) repair what
has one well-defined repair and say what was repaired.

:func:`load_checked` reads the input, then runs the document rules
(:mod:`tweenkit.rules`) on a glTF input. A file the reader refuses (non-increasing
times, count mismatches, unresolved references, NaN, …) is refused with the
reader's own one-line message, ``force`` or not. Otherwise, without ``force``,
any finding at error severity refuses the file with an
:class:`~tweenkit.errors.InputError` naming the file, the JSON pointer and the code. With ``force``, the errors must all be of a kind in
:data:`REPAIRABLE`; the scene is then repaired (:func:`repair_scene`) and the
repairs come back as data, one :class:`Repair` per channel and kind:

* **non-unit rotation keys** (``ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION``)
  are divided by their length. LINEAR and STEP keys are already normalized
  by the reader (the curve a player shows); a CUBICSPLINE key's value *and
  both tangents* are divided by the value's length, so the curve near the
  key keeps its direction. Zero-length keys have no direction: not repairable.
* **hemisphere flips** (``TWEENKIT_ROTATION_HEMISPHERE_FLIP``, a warning):
  each LINEAR or STEP rotation key takes the sign that puts it in the
  previous key's hemisphere. The glTF curve (short-arc slerp, or a hold) is
  the same rotation at every time; nlerp players stop spinning the long way.
  CUBICSPLINE keys are left alone (flipping a key changes the Hermite curve).
* **missing min/max** and **byteStride on animation accessors**: the channel
  is written with new accessors, which always have min/max and no stride.

Everything else (non-increasing or negative times, count or format errors,
unresolved references, NaN, duplicate targets, …) has no single right
answer and is refused even with ``force``. USD inputs have no document rules:
they are never refused here, and nothing is repaired.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tweenkit.errors import InputError
from tweenkit.io import GLTF_SUFFIXES, load
from tweenkit.io.gltf_document import load_document
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track
from tweenkit.rules import (
    ALL_RULES,
    UNIT_TOLERANCE,
    Finding,
    RuleConfig,
    check_document,
)

NON_UNIT = "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"
NO_BOUNDS = "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS"
BYTESTRIDE = "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE"

#: Error codes ``force`` repairs, and how.
REPAIRABLE = {
    NON_UNIT: "rotation keys divided by their length (CUBICSPLINE: value and tangents)",
    NO_BOUNDS: "input accessor written anew, with min/max",
    BYTESTRIDE: "accessors written anew, tightly packed",
}


@dataclass
class Repair:
    """One repair: the code it answers, where (JSON pointer), and a one-line message."""

    code: str
    pointer: str
    message: str

    def __str__(self) -> str:
        return self.message


def _detail(f: Finding, file: str) -> str:
    """A finding's message without its ``file: pointer:`` prefix."""
    for prefix in (f"{file}: {f.pointer}: ", f"{file}: "):
        if f.message.startswith(prefix):
            return f.message[len(prefix):]
    return f.message


def _refusal(path, errors: list[Finding], tail: str) -> InputError:
    first = errors[0]
    codes = sorted({e.code for e in errors})
    more = f" ({len(errors)} spec errors in all: {', '.join(codes)})" if len(errors) > 1 else ""
    return InputError(path, first.pointer, f"{first.code}: {_detail(first, str(path))}{more}; {tail}")


def load_checked(path, *, force: bool = False, config: RuleConfig = ALL_RULES, uri_root=None):
    """``(scene, repairs)`` for a resample of ``path``.

    Raises :class:`~tweenkit.errors.InputError` for an unreadable file, for
    spec errors without ``force``, and for spec errors ``force`` cannot repair.
    ``repairs`` is a list of :class:`Repair` (empty without ``force``).
    """

    path = Path(path)
    try:
        scene = load(path, uri_root=uri_root)
    except InputError as exc:
        # Nothing that stops the reader is repairable. The reader's message points at the
        # exact field; the codes check gives the same file follow it.
        errors = _document_errors(path, config, uri_root) if path.suffix.lower() in GLTF_SUFFIXES else []
        codes = f" ({', '.join(dict.fromkeys(e.code for e in errors))})" if errors else ""
        if not force and not codes:
            raise
        tail = "; `force` cannot repair this (tweenkit cannot read the animation)" if force else ""
        raise InputError(exc.file, exc.where, f"{exc.message}{codes}{tail}") from None
    findings: list[Finding] = []
    if scene.format == "gltf" and path.suffix.lower() in GLTF_SUFFIXES:
        findings, unreadable = check_document(scene.document, config)
        if unreadable is not None:
            raise unreadable
    errors = [f for f in findings if f.severity == "error"]
    if errors and not force:
        fixable = all(e.code in REPAIRABLE for e in errors)
        raise _refusal(path, errors, "`force` repairs " + ("them" if fixable else "non-unit keys, missing min/max "
                                                              "and byteStride, not the others")
                       + "; `tweenkit check` lists the findings")
    if errors:
        stuck = [e for e in errors if e.code not in REPAIRABLE]
        if stuck:
            raise _refusal(path, stuck, f"`force` cannot repair {stuck[0].code} (no single right repair)")
    if not force:
        return scene, []
    return repair_scene(scene, findings)


def _document_errors(path: Path, config: RuleConfig, uri_root) -> list[Finding]:
    """The error findings of the document rules on a glTF the reader refused; empty when
    even its JSON cannot be read."""

    try:
        doc = load_document(path, uri_root=uri_root)
    except InputError:
        return []
    return [f for f in check_document(doc, config)[0] if f.severity == "error"]


def _sampler_refs(findings, code: str) -> set[tuple[int, int]]:
    """(animation, sampler) pairs named by findings of ``code`` (pointers /animations/a/samplers/s/...)."""
    out = set()
    for f in findings:
        parts = f.pointer.split("/")
        if f.code == code and len(parts) >= 5 and parts[1] == "animations" and parts[3] == "samplers":
            try:
                out.add((int(parts[2]), int(parts[4])))
            except ValueError:
                pass
    return out


def repair_scene(scene, findings=()):
    """``(repaired scene, repairs)``: see the module docstring. glTF scenes only; others
    come back unchanged. Every repaired channel gets a new Track (so a writer writes it
    anew, even in an animation that is not resampled)."""
    if scene.format != "gltf":
        return scene, []
    rewrite = {code: _sampler_refs(findings, code) for code in (NO_BOUNDS, BYTESTRIDE)}
    doc = scene.document
    repairs: list[Repair] = []
    animations = []
    for anim in scene.animations:
        channels = []
        for ch in anim.channels:
            track, notes = _repair_track(ch, doc)
            s = ch.track.meta.get("sampler")
            for code, part, what in ((NO_BOUNDS, "/input", "written with min/max"),
                                     (BYTESTRIDE, "", "written without byteStride")):
                if (anim.index, s) in rewrite[code]:
                    notes.append((code, f"/animations/{anim.index}/samplers/{s}{part}", what))
            if notes and track is ch.track:
                track = _copy(ch.track)
            subject = f"{anim.label} / {scene.node_name(ch.node)} {ch.path}"
            for code, pointer, what in notes:
                repairs.append(Repair(code, pointer, f"{scene.path}: {pointer}: {subject}: {what}"))
            channels.append(ch.with_track(track) if track is not ch.track else ch)
        animations.append(type(anim)(anim.name, anim.index, channels, list(anim.passthrough), dict(anim.source)))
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


def _repair_track(ch, doc):
    """(track, [(code, pointer, what)]) for one channel's rotation repairs."""
    tr = ch.track
    notes = []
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
        notes.append(("ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION", out_pointer,
                      f"normalized {count} ({how}; largest |‖q‖ − 1| was {err:.4g})"))
    if new.interpolation in ("LINEAR", "STEP") and new.keys >= 2:
        d = np.einsum("ij,ij->i", new.values[1:], new.values[:-1])
        if np.any(d < 0):
            values = Q.unflip(new.values)
            flipped = int(np.sum(np.any(values != new.values, axis=1)))
            new = _copy(new if new is not tr else tr, values)
            notes.append(("TWEENKIT_ROTATION_HEMISPHERE_FLIP", out_pointer,
                          f"unflipped {flipped} key(s) into their predecessor's hemisphere "
                          f"({int(np.sum(d < 0))} flip(s); the same rotations)"))
    return new, notes
