"""Never make a compressed input bigger: new animation data of a meshopt-compressed glTF is
written compressed, at the precision the input stored it at.

``resample`` and ``reduce`` replace animation tracks. Written as float32, a gltfpack ``-c``
file's animation grows several times over. :func:`like_input` instead marks each new
track for EXT_meshopt_compression (:mod:`tweenkit.io.compression.meshopt_track`) with the
bit depth and exponent mode its source channel had (read back from the input's bytes by
:func:`tweenkit.io.compression.meshopt_precision.sampler_precisions`); a channel the input
stored uncompressed, in a file that compresses others, is stored losslessly (float32, no
filter, still meshopt-coded). Times are stored losslessly.

With bounds (``reduce``, ``resample --reduce``), the stored scene is measured against the
source and a channel the input's precision pushes past its bound gets more bits
(:func:`tweenkit.operations.compact.verified`): the bound still holds on the bytes written.
Without bounds (a plain ``resample``) nothing is measured here; the ``--report`` measures
the stored values, so it includes the quantization.
"""
from __future__ import annotations

from pathlib import Path

from tweenkit.formats import GLTF_SUFFIXES
from tweenkit.model.scene import Scene


def precisions(source: Scene, output) -> dict:
    """What :func:`like_input` and :func:`reduction_options` work from: the precision of each
    of ``source``'s compressed sampler outputs
    (:func:`~tweenkit.io.compression.meshopt_precision.sampler_precisions`), or ``{}`` when
    ``output`` is not glTF or ``source`` has no compressed animation (then both do nothing).
    The pipelines read it once per file (it decodes the views' streams again)."""
    from tweenkit.io.gltf.document import GltfDocument

    doc = source.document
    if Path(output).suffix.lower() not in GLTF_SUFFIXES or not isinstance(doc, GltfDocument) \
            or not (doc.raw.get("extensionsUsed") or []):
        return {}
    from tweenkit.io.compression.meshopt_precision import sampler_precisions

    return sampler_precisions(doc)


#: Inputs stored at fewer bits than this (gltfpack -cc's 12-bit QUATERNION rotations) are
#: reduced at a share of the bounds; at 16 bits a 0.05° bound has room enough as it is
#: (on robot.gltfpack-c and robot.gt-meshopt a share costs 4-6 % more bytes).
COARSE_BITS = 15


def reduction_options(options, found: dict):
    """The bounds a reduction should run at: ``options`` as they are, or, when
    :func:`like_input` will store the result at a coarse input precision (``found``, from
    :func:`precisions`: fewer than :data:`COARSE_BITS` bits), at
    :func:`tweenkit.operations.compact.key_share` of them, so the quantization has room inside
    the user's bounds (reduced at the full bound, every channel the input's bits do not fit
    would be raised to more bits or to float32)."""
    if options is None or not any(b is not None and b < COARSE_BITS for b, _ in found.values()):
        return options   # float32 or 16-bit keys leave a reduction at the full bound room enough
    from tweenkit.operations.compact import keyed

    return keyed(options)


def _input_bytes(source: Scene) -> int:
    from tweenkit.io.compression.meshopt_precision import animation_bytes

    return animation_bytes(source.document)


def _unchanged(source: Scene, new: Scene, summary, before: int) -> tuple[Scene, list[str]]:
    """The source's animation as it is (its compressed data copied by the writer), the
    summary saying every channel was kept: a reduction that stores bigger than the input
    (irregular keys delta-encode worse than a compressed bake) is not worth writing."""
    after = summary.stored_bytes
    for c in summary.channels:
        c.action, c.keys_out, c.interpolation_out = "kept", c.keys_in, c.interpolation_in
        c.max_error, c.error_time, c.within_bound, c.storage = 0.0, None, True, None
    summary.stored_bytes = None
    return new.replace_animations(list(source.animations)), [
        f"the input's animation is meshopt-compressed and the reduction would store it in {after:,} bytes, "
        f"not fewer than its {before:,}: written unchanged (exact)"]


def like_input(source: Scene, new: Scene, found: dict, *, options=None, summary=None,
               unchanged_if_bigger: bool = False) -> tuple[Scene, list[str]]:
    """``new`` (made from ``source``) with its new tracks stored as ``source`` stores its
    animation (``found``, from :func:`precisions`: nothing is done when it is empty); and the
    notes saying so. ``options`` / ``summary``: a reduction's :class:`~tweenkit.operations.reduce.ReduceOptions`
    and :class:`~tweenkit.operations.reduce.ReduceSummary`, whose bounds then still hold.
    ``unchanged_if_bigger`` (``reduce``): when the stored reduction is no smaller than the
    input's animation, the input's animation is kept as it is (:func:`_unchanged`)."""
    if not found:
        return new, []
    from tweenkit.operations import compact as C

    original = getattr(new.document, "original_tracks", {}) or {}

    def precision(anim, ch):
        ci = ch.source.get("channel")
        if original.get((anim.index, ci)) is ch.track:
            return None   # untouched: the writer copies its compressed data as it is
        return found.get((anim.index, ci), (None, "shared_vector"))

    plan = C.plan_from(new, precision)
    if not plan.bits:
        return new, []
    if options is not None and summary is not None:
        stored, _, rounds = C.verified(source, new, plan, summary, options)
        checked = f"; bounds checked on the decoded bytes in {rounds} measure(s)"
        before = _input_bytes(source)
        if unchanged_if_bigger and summary.stored_bytes is not None and summary.stored_bytes >= before:
            return _unchanged(source, new, summary, before)
    else:
        stored, checked = C.store(new, plan), ""
    paths = {(a.index, i): c.path for a in new.animations for i, c in enumerate(a.channels)}
    depths = sorted({(paths[k], b) for k, b in plan.bits.items()}, key=str)
    said = ", ".join(f"{p} {'float32' if b is None else f'{b}-bit'}" for p, b in depths[:6])
    more = f", and {len(depths) - 6} more" if len(depths) > 6 else ""
    return stored, [f"the input's animation is meshopt-compressed: {len(plan.bits)} new track(s) written "
                    f"with EXT_meshopt_compression at its precision ({said}{more}){checked}"]
