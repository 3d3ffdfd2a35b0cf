"""Opening a USD stage as hostile input: only regular files reach pxr (the root layer, and the
local sublayers, references and payloads it names; a binary one only after a bounded child
process read it, :mod:`tweenkit.io.usd.guard`), USD's own diagnostics are captured into
one message, and the time-code rate is resolved and checked (finite, positive, never merging
two samples into one time). :class:`UsdDocument` is what a read keeps of the stage.
:mod:`tweenkit.io.usd.read` builds the scene from it.
"""
from __future__ import annotations

import math
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tweenkit.errors import InputError
from tweenkit.extras import missing
from tweenkit.io.files.atomic import note_read
from tweenkit.io.files.resources import check_input, kind_of
from tweenkit.io.usd.diagnostics import captured, one_line
from tweenkit.io.usd.guard import preflight

#: Default timeCodesPerSecond when no layer says otherwise (USD's fallback).
FALLBACK_TCPS = 24.0
#: Name of the Animation that holds the Xformables' op channels.
XFORM_ANIMATION = "xformOps"


def pxr_modules():
    """The pxr modules tweenkit uses, imported on first use (actionable message when missing)."""
    try:
        from pxr import Gf, Pcp, Sdf, Tf, Usd, UsdGeom, UsdSkel, UsdUtils, Vt  # noqa: F401
    except ImportError as exc:  # usd-core is the extra "usd"

        raise missing("usd", "reading or writing USD", str(exc)) from None
    import pxr

    return pxr


# ---------------------------------------------------------------------------------------------
# The USD boundary: Gf (real-first quaternions, row-vector matrices) <-> numpy (x, y, z, w;
# column-vector matrices). Nothing else in tweenkit sees Gf's layout.

def gf_quat_to_xyzw(q) -> np.ndarray:
    """A GfQuat{f,d,h} (real first) as a numpy ``(4,)`` array in x, y, z, w."""
    im = q.GetImaginary()
    return np.array([im[0], im[1], im[2], q.GetReal()], dtype=np.float64)


def quats_from_vt(arr) -> np.ndarray:
    """A VtQuat{f,d,h}Array as ``(N, 4)`` x, y, z, w (Gf stores the imaginary part first)."""
    return np.array([gf_quat_to_xyzw(q) for q in arr], dtype=np.float64).reshape(-1, 4)


def gf_matrix_to_numpy(m) -> np.ndarray:
    """A GfMatrix4d (row vectors, translation in row 3) as a column-vector ``(4, 4)`` matrix."""
    return np.array(m, dtype=np.float64).reshape(4, 4).T


# ---------------------------------------------------------------------------------------------
# Time


def _valid_rate(value) -> bool:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return False
    return math.isfinite(v) and v > 0


def resolve_tcps(root, session=None) -> tuple[float, str]:
    """timeCodesPerSecond in USD's order and where it came from; InputError when invalid.

    Order: session tcps, root tcps, session fps, root fps, then 24. Reads
    layer metadata only (safe before any time-sample query).
    """
    candidates = []
    for layer, label in ((session, "session layer"), (root, "root layer")):
        if layer is not None and layer.HasTimeCodesPerSecond():
            candidates.append((layer.timeCodesPerSecond, f"{label} timeCodesPerSecond", layer))
    for layer, label in ((session, "session layer"), (root, "root layer")):
        if layer is not None and layer.HasFramesPerSecond():
            candidates.append((layer.framesPerSecond, f"{label} framesPerSecond", layer))
    if not candidates:
        return FALLBACK_TCPS, "fallback (24)"
    value, label, layer = candidates[0]
    if not _valid_rate(value):
        raise InputError(layer.identifier if layer is not None else None, "/",
                         f"{label.split()[-1]} is {value:g}; expected a finite positive number "
                         "(time codes cannot be converted to seconds)")
    return float(value), label


def check_seconds(file, doc, codes, seconds, where: str) -> None:
    """Refuse a rate that turns authored time codes into unusable seconds: not finite (in
    float64 or float32), or distinct samples mapped to one time (in float64 or float32, the
    precision of glTF times), which would silently collapse keys. ``where`` in the message
    is ``/`` (the stage's metadata); the attribute is named in the text."""
    codes = np.asarray(codes, dtype=np.float64)
    seconds = np.asarray(seconds, dtype=np.float64)
    if not len(codes):
        return
    source = doc.tcps_source.split()
    if source[-1].endswith("PerSecond"):  # "root layer timeCodesPerSecond"
        what = f"the {' '.join(source[:-1])}'s {source[-1]} = {doc.tcps:g}"
    else:
        what = f"timeCodesPerSecond = {doc.tcps:g} (USD's fallback)"
    with np.errstate(over="ignore", invalid="ignore"):
        s32 = seconds.astype(np.float32)
    bad = ~(np.isfinite(seconds) & np.isfinite(s32))
    if np.any(bad):
        k = int(np.argmax(bad))
        raise InputError(file, "/", f"{what} makes time code {codes[k]:g} of {where or 'an attribute'} "
                         f"{seconds[k]:g} s, which is not a finite time in float32")
    distinct = np.diff(codes) > 0
    merged = distinct & ~((np.diff(seconds) > 0) & (np.diff(s32) > 0))
    if np.any(merged):
        k = int(np.argmax(merged))
        raise InputError(file, "/", f"{what} maps the distinct time samples {codes[k]:g} and {codes[k + 1]:g} "
                         f"of {where or 'an attribute'} to one time in seconds ({s32[k]:g} s in float32); "
                         "tweenkit refuses to collapse keys")


def _check_layer_rates(stage, path: Path):
    """Refuse a stage when any layer it uses declares a rate that is not finite and positive."""
    for layer in stage.GetUsedLayers():
        if layer.anonymous:
            continue
        for has, get, what in ((layer.HasTimeCodesPerSecond, "timeCodesPerSecond", "timeCodesPerSecond"),
                               (layer.HasFramesPerSecond, "framesPerSecond", "framesPerSecond")):
            if has() and not _valid_rate(getattr(layer, get)):
                raise InputError(path, "/", f"layer {layer.identifier} declares {what} = "
                                 f"{getattr(layer, get):g}; expected a finite positive number")
            if has():
                break


# ---------------------------------------------------------------------------------------------
# The document


@dataclass
class UsdDocument:
    """A loaded USD stage: handles, the resolved rate and what the writer needs.

    ``tcps`` is the resolved timeCodesPerSecond (``tcps_source`` says from
    where); ``start_code`` / ``end_code`` the root layer's authored
    startTimeCode / endTimeCode (None when not authored). ``original_tracks``
    maps ``(path kind, where)`` to each track as read, so the writer can
    evaluate the source curve (and tell untouched channels from new ones).
    """

    path: Path
    stage: object
    root_layer: object
    tcps: float
    tcps_source: str
    start_code: float | None
    end_code: float | None
    original_tracks: dict = field(default_factory=dict)
    #: prim path -> the RotationOps of its stack (stack order), for the writer
    xform_ops: dict = field(default_factory=dict)
    mesh_prims: list = field(default_factory=list)
    skinning: dict = field(default_factory=dict)
    #: notes on what USD itself reported while the file was read (also in ``Scene.notes``)
    diagnostics: list = field(default_factory=list)
    #: glTF node index -> its glTF parent (None: a root), as ``tweenkit convert`` recorded the
    #: hierarchy it came from; None when the stage was not converted from glTF
    gltf_parents: dict | None = None
    _geometry: dict = field(default_factory=dict)

    def seconds(self, codes) -> np.ndarray:
        return np.asarray(codes, dtype=np.float64) / self.tcps

    def time_codes(self, seconds) -> np.ndarray:
        return np.asarray(seconds, dtype=np.float64) * self.tcps

    def mesh_positions(self, mesh: int) -> np.ndarray:
        """Points of a mesh prim ``(V, 3)`` in its own space, at the default / earliest time
        (a Boundable without points gives its extent's corners)."""
        key = ("positions", mesh)
        if key not in self._geometry:
            with captured():  # evaluated on demand, after read(): USD's messages stay quiet here too
                self._geometry[key] = self._points(mesh)
        return self._geometry[key]

    def _points(self, mesh: int) -> np.ndarray:
        if not 0 <= mesh < len(self.mesh_prims):
            return np.zeros((0, 3))
        pxr = pxr_modules()
        prim = self.stage.GetPrimAtPath(self.mesh_prims[mesh])
        if not prim:
            return np.zeros((0, 3))
        for name in ("points", "extent"):
            attr = prim.GetAttribute(name)
            if not attr:
                continue
            value = attr.Get(pxr.Usd.TimeCode.Default())
            if value is None:
                value = attr.Get(pxr.Usd.TimeCode.EarliestTime())
            if value is None:
                continue
            try:
                pts = np.array(value, dtype=np.float64).reshape(-1, 3)
            except (TypeError, ValueError):
                continue
            if name == "extent" and len(pts) == 2:
                lo, hi = pts
                pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts):
                return pts
        return np.zeros((0, 3))

    def skinned_vertices(self, mesh: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bind-pose points in skeleton space ``(V, 3)`` (geomBindTransform applied), joint
        slots ``(V, K)`` into the mesh's skin joints, and weights ``(V, K)``."""
        if mesh in self.skinning:
            return self.skinning[mesh]
        return np.zeros((0, 3)), np.zeros((0, 4), np.int64), np.zeros((0, 4))


# ---------------------------------------------------------------------------------------------
# Opening


_WHERE = re.compile(r"in <(/[^>]*)>")
_LINE = re.compile(r":(\d+):(\d+): (.*?)(?: in </[^>]*>)?\s*'?\s*$", re.S)
_INTERNAL = re.compile(r"pxrInternal_v\d+_\d+_\d+__pxrReserved__(?:_+pegtl)?::")
_BLOCK = re.compile(r"Error in '[^']*' at line \d+ in file [^:]*: '?")


def tf_message(exc: Exception) -> tuple[str, str]:
    """(prim path, one-line message) from a Tf error (parser errors name both)."""
    text = str(exc)[:20000]  # a failing call can carry thousands of errors
    where = ""
    m = _WHERE.search(text)
    if m:
        where = m.group(1)
    blocks = [b.strip() for b in _BLOCK.split(text) if b.strip()]
    with_line = [b for b in blocks if _LINE.search(b)]
    if with_line:
        line = _LINE.search(with_line[-1])
        msg = f"line {line.group(1)}:{line.group(2)}: {line.group(3).strip()}"
    else:
        msg = _WHERE.sub("", blocks[-1] if blocks else text).strip(" '\n\t")
    return where, one_line(_INTERNAL.sub("", msg))


def _not_regular(path) -> str | None:
    """Why ``path`` is not a regular file USD may open (None when it is one, or is missing).

    ``os.stat`` follows symlinks and never opens the file, so a FIFO or a device
    (``/dev/zero``, a symlink to one) cannot block or stream forever here.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        return f"cannot be examined: {exc.strerror or exc}"
    return None if stat.S_ISREG(st.st_mode) else f"is {kind_of(st.st_mode)}, not a regular file"


#: Layers followed when checking what a file sublayers / references before composing.
MAX_DEPENDENCY_LAYERS = 10000


def _check_dependencies(pxr, root, path: Path) -> list:
    """Refuse a stage whose sublayers, references or payloads name a local path that is not a
    regular file (a FIFO would block composition, a device stream forever); returns the
    dependency layers opened on the way (kept alive so composing reuses them).

    Followed: asset paths Sdf lists as composition dependencies of each layer
    (``GetCompositionAssetDependencies``), anchored to their layer. Not followed:
    paths only a custom resolver or search path resolves, paths inside a package
    (``a.usdz[b.usd]``), value-clip assets and variable expressions.
    """
    Sdf, Tf = pxr.Sdf, pxr.Tf
    kept, seen, todo = [], {root.identifier}, [root]
    while todo and len(seen) < MAX_DEPENDENCY_LAYERS:
        layer = todo.pop()
        try:
            deps = list(layer.GetCompositionAssetDependencies())
        except Exception:  # noqa: BLE001 - older pxr: composition reports what it finds
            return kept
        for asset in deps:
            if not asset or "[" in asset or "://" in asset or asset.startswith("`"):
                continue
            try:
                full = Sdf.ComputeAssetPathRelativeToLayer(layer, asset)
            except Exception:  # noqa: BLE001
                continue
            if not full or "[" in full or full in seen or not os.path.isabs(full):
                continue
            seen.add(full)
            why = _not_regular(full)
            if why is not None:
                where = "/" if asset in list(layer.subLayerPaths) else ""
                raise InputError(path, where, f"layer {layer.identifier} refers to {asset} ({full}), which {why}")
            if not os.path.isfile(full):
                continue  # missing: composition reports it (and read() refuses it)
            preflight(full, path)  # a binary layer is read in a bounded child first
            try:
                dep = Sdf.Layer.FindOrOpen(full)
            except Tf.ErrorException:
                continue  # composition reports it
            if dep is not None:
                kept.append(dep)
                todo.append(dep)
    return kept


def open_stage(path: Path, diag=None):
    """(stage, root layer, tcps, tcps source): the root layer's rate is checked first.

    Call it inside :func:`~tweenkit.io.usd.diagnostics.captured` (``diag``, whose
    first error completes a message when pxr fails without raising)."""
    pxr = pxr_modules()
    Sdf, Usd, Tf = pxr.Sdf, pxr.Usd, pxr.Tf

    def said(prefix: str) -> str:
        first = diag.poll().first_error() if diag is not None else None
        return f"{prefix}{first}" if first else ""

    check_input(path)
    preflight(path)  # a binary layer (crate, usdz) is read in a bounded child first
    try:
        root = Sdf.Layer.FindOrOpen(str(path))
    except Tf.ErrorException as exc:
        where, msg = tf_message(exc)
        raise InputError(path, where, f"not a readable USD layer: {msg}") from None
    if root is None:
        raise InputError(path, "", "not a readable USD layer" + (said(": ") or
                                                                 " (unknown format or empty file)"))
    tcps, source = resolve_tcps(root, None)  # before anything can query time samples
    root.Reload()  # a layer already open in this process may be stale (a file rewritten since)
    deps = _check_dependencies(pxr, root, path)  # before composing opens them
    try:
        stage = Usd.Stage.Open(root, Usd.Stage.LoadAll)
    except Tf.ErrorException as exc:
        where, msg = tf_message(exc)
        raise InputError(path, where, f"cannot compose the stage: {msg}") from None
    if stage is None:
        raise InputError(path, "", "cannot compose the stage" + said(": "))
    del deps
    _check_layer_rates(stage, path)
    for layer in stage.GetUsedLayers():
        if not layer.anonymous and layer.realPath:
            note_read(layer.realPath.split("[")[0])  # a .usdz member: its package; no output may replace it
        if not layer.anonymous and layer is not root:
            layer.Reload()
    tcps2, source2 = resolve_tcps(root, stage.GetSessionLayer())
    return stage, root, tcps2, source2


def composition_problems(stage, path: Path) -> list[str]:
    """Refuse layers that cannot be opened; other composition errors become notes."""
    pxr = pxr_modules()
    notes = []
    missing = {pxr.Pcp.ErrorType_InvalidAssetPath, pxr.Pcp.ErrorType_InvalidSublayerPath}
    try:
        errors = stage.GetCompositionErrors()
    except Exception:  # noqa: BLE001 - older pxr without the call
        errors = []
    # pxr composes in parallel, so it lists its errors in no fixed order: they are sorted by
    # their text, so that the error named and the note's example are the same on every run.
    texts = [" ".join(str(err).split()) for err in errors]
    for text, err in sorted(zip(texts, errors), key=lambda pair: pair[0]):
        site = getattr(err, "rootSite", None)
        where = str(site.path) if site is not None and hasattr(site, "path") else ""
        if err.errorType in missing:
            raise InputError(path, where, text)
    if errors:
        notes.append(f"{len(errors)} composition error(s) in the stage (first: {min(texts)})")
    return notes
