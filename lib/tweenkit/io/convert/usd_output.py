"""glTF scene -> a USD file: the one place ``convert`` writes its USD output.

``.usdc`` is written as it is authored (:class:`CrateSink`); any other suffix (``.usda``,
``.usd``) is a stage in memory exported by :func:`~tweenkit.io.usd.write.export_bytes`.
Either way the file lands through :func:`~tweenkit.io.usd.write.write_output` (atomic, guarded),
and the values are the same: only the crate file's layout differs.

Why stream: a layer in memory holds every time sample as a map node plus a heap value
(~95 bytes a sample in Sdf's data), and ``Export`` to crate packs them again beside a
dedup table (~160 bytes a sample more): a 32 MB glTF of 2 M keys (bench P5) peaked at
734 MB. A crate layer that is a file (``Sdf.Layer.CreateNew``) saved every
:data:`SAVE_EVERY` values appends only the new values to its file and afterwards reads the
written ones from there when asked, so the samples in memory never exceed one interval.
What a save rewrites (the small structural sections: tokens, paths, specs, fields) is left
as dead bytes in the file; the interval grows with the attributes written so far so that
this stays a small fraction of the samples (~1% on P5).
"""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from tweenkit.errors import OutputError
from tweenkit.io.convert.usd_from_gltf import stage_from_gltf
from tweenkit.io.usd.diagnostics import tf_error_text
from tweenkit.io.usd.write import export_bytes, private_dir, write_output

#: Values (a quatf sample is one; a quatf[] sample of J joints is J) authored between saves at
#: least. Lower saves memory (~55 bytes a value in crate's in-memory data) and costs a save each.
SAVE_EVERY = 50_000
#: ... and at least this many values per attribute authored so far: each save rewrites the
#: structure of every spec so far, which must stay small next to the new values.
VALUES_PER_ATTRIBUTE = 64
#: Target suffixes written through a :class:`CrateSink` (``.usd`` may be text, by
#: ``USD_DEFAULT_FILE_FORMAT``, and is exported from memory).
STREAMED = (".usdc",)


class CrateSink:
    """A crate layer saved to ``folder/layer.usdc`` every :data:`SAVE_EVERY` values or more.

    :func:`~tweenkit.io.convert.usd_from_gltf.stage_from_gltf` makes its stage on
    :attr:`layer` and calls :meth:`authored` with the count of values of each attribute it
    fills; :meth:`finish` saves the rest and returns the file. ``target`` names the output
    in errors."""

    def __init__(self, pxr, folder: Path, target: Path):
        self.pxr, self.target = pxr, target
        self.path = folder / "layer.usdc"
        self.pending = 0
        self.attributes = 0
        self.saves = 0
        try:
            self.layer = pxr.Sdf.Layer.CreateNew(str(self.path))
        except pxr.Tf.ErrorException as exc:
            raise self._failed(exc) from None
        if not self.layer:
            raise self._failed(None)

    def authored(self, values: int) -> None:
        """One attribute's ``values`` were authored: save when the interval is full."""
        self.pending += values
        self.attributes += 1
        if self.pending >= max(SAVE_EVERY, VALUES_PER_ATTRIBUTE * self.attributes):
            self.save()

    def save(self) -> None:
        try:
            ok = self.layer.Save()
        except self.pxr.Tf.ErrorException as exc:
            raise self._failed(exc) from None
        if not ok:
            raise self._failed(None)
        self.pending = 0
        self.saves += 1

    def finish(self) -> Path:
        self.save()
        return self.path

    def _failed(self, exc) -> OutputError:
        why = tf_error_text(exc) if exc is not None else None
        return OutputError(f"{self.target}: cannot write: USD could not save the layer (writing a temporary "
                           f"file in {self.path.parent.parent})" + (f": {why}" if why else ""))


@contextmanager
def crate_sink(pxr, target: Path):
    """A :class:`CrateSink` in a private temporary folder (never the target's), removed after."""
    with private_dir(target) as work:
        yield CrateSink(pxr, work, target)


def write_usd_from_gltf(pxr, scene, fps: float | None, target: Path) -> tuple[list[Path], list[str]]:
    """Convert ``scene`` to the USD file ``target`` (``fps``: see :func:`stage_from_gltf`);
    returns the files written and the notes. Call inside
    :func:`~tweenkit.io.usd.diagnostics.captured`."""
    target = Path(target)
    if target.suffix.lower() in STREAMED:
        with crate_sink(pxr, target) as sink:
            stage, notes = stage_from_gltf(scene, fps, sink)
            del stage  # the stage's caches go before the copy; the layer lives in the sink
            return write_output(target, sink.finish()), notes
    stage, notes = stage_from_gltf(scene, fps)
    return write_output(target, export_bytes(pxr, stage.GetRootLayer(), target)), notes
