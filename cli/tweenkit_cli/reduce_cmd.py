"""``tweenkit reduce INPUT -o OUTPUT``: drop keys within a guaranteed error bound.

A plain function with Typer-annotated parameters; ``app.py`` registers it
with ``app.command("reduce")(reduce)``. Heavy modules (numpy, the library)
are imported inside the function, so ``tweenkit --help`` stays fast. The
exit code is returned: 0 when every channel is within its bound, 1 when a
bound could not be met (the file is still written, keeping every key where
it was needed), 2 for usage errors and bad input (raised, mapped in
``app.main``).

Messages go to stderr: the overall line and notes; ``--verbose`` adds one line per
channel (keys before and after, the achieved error); ``--quiet`` none. A missed
bound (exit 1) always leaves one line naming the worst channels that missed it,
``--quiet`` or not.
``--report`` writes the summary as JSON (format in cli/README.md).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from . import exits
from .options import force_option, max_samples_option, quiet_option, request, run, uri_root_option, verbose_option

#: How each path's error is printed: (suffix, format).
_UNITS = {"rotation": ("°", "{:.4g}"), "translation": (" units", "{:.3g}"),
          "scale": (" (ratio)", "{:.3g}"), "weights": ("", "{:.3g}")}


def _err(path: str, value: float | None) -> str:
    suffix, fmt = _UNITS.get(path, ("", "{:.3g}"))
    return "-" if value is None else fmt.format(value) + suffix


#: Channels that missed their bound named without ``--verbose``; the count says how many in all.
MISSED_SHOWN = 3


def _storage(s) -> str:
    """``; stored QUATERNION 12-bit`` for a compact channel (else "")."""
    if s is None:
        return ""
    how = "float32" if s.bits is None else f"{s.bits}-bit"
    return f"; stored {s.filter} {how}" + (f" ({s.mode})" if s.mode else "")


def _channel_line(c) -> str:
    dist = "" if c.max_distance is None else f", shell {c.max_distance:.3g} units"
    mark = "" if c.within_bound else "  [bound not met]"
    out = c.interpolation_out or "dropped"
    err = c.max_error if c.storage is None or c.storage.error is None else c.storage.error
    return (f"  {c.animation} / {c.node} {c.path} ({c.interpolation_in} -> {out}): "
            f"{c.keys_in} -> {c.keys_out} keys ({c.action}), max {_err(c.path, err)}{dist}"
            f"{_storage(c.storage)}{mark}")


def summary_lines(src: Path, dst: Path, summary, notes, verbose: bool = False) -> list[str]:
    """stderr lines for a :class:`tweenkit.operations.reduce.ReduceSummary`: with ``verbose`` one
    per channel, then the overall line, ``note:`` lines, and a ``warning:`` naming the worst of
    the channels that missed their bound (``--report`` lists every channel)."""
    lines = [_channel_line(c) for c in summary.channels] if verbose else []
    o = summary.options
    bounds = [f"--max-angle {o.max_angle_deg:g}°" if o.max_angle_deg is not None else None,
              f"--max-translation {o.max_translation:g}" if o.max_translation is not None else None,
              f"--max-scale {o.max_scale:g}" if o.max_scale is not None else None,
              f"--max-weight {o.max_weight:g}" if o.max_weight is not None else None,
              f"--max-distance {o.max_distance:g}" if o.max_distance is not None else None]
    achieved = [f"{p} {_err(p, summary.max_error(p))}" for p in ("rotation", "translation", "scale", "weights")
                if any(c.path == p for c in summary.channels)]
    d = summary.to_dict()["summary"]
    if d["max_distance"] is not None:
        achieved.append(f"shell {d['max_distance']:.3g} units")
    anims = len({c.animation_index for c in summary.channels})
    pct = 100.0 * d["ratio"]
    lines.append(f"{src} -> {dst}: {anims} animation(s), {d['channels']} channel(s), {d['keys_in']} keys in, "
                 f"{d['keys_out']} keys out ({pct:.1f}%); max error {', '.join(achieved) or '-'} "
                 f"(bounds: {', '.join(b for b in bounds if b)})")
    lines += [f"note: {n}" for n in notes]
    return lines


def missed(src: Path, dst: Path, summary, verbose: bool = False) -> str | None:
    """Why a reduction exits 1, one line naming the worst channels that missed their bound (the
    command returns it as :func:`tweenkit_cli.exits.failed`, which ``--quiet`` never silences);
    None when every bound was met."""
    bad = sorted((c for c in summary.channels if not c.within_bound),
                 key=lambda c: -((c.max_error / c.bound) if c.bound else c.max_error))
    if not bad:
        return None
    named = ", ".join(f"{c.animation} / {c.node} {c.path} {_err(c.path, c.max_error)} at {c.error_time:g} s"
                      for c in bad[:MISSED_SHOWN])
    more = f", and {len(bad) - MISSED_SHOWN} more" if len(bad) > MISSED_SHOWN else ""
    return (f"{src} -> {dst}: {len(bad)} channel(s) could not meet the bound even keeping every key there, "
            f"worst first: {named}{more}" + ("" if verbose else " (--verbose lists every channel)"))


def verdict(src: Path, dst: Path, summary, verbose: bool = False) -> int:
    """The exit code of a reduction (``reduce``, ``resample --reduce``): 0, or 1 with :func:`missed`."""
    why = missed(src, dst, summary, verbose)
    return exits.OK if why is None else exits.failed(why)


def reduce(
    input: Path = typer.Argument(..., help="Input .gltf, .glb or .usd* file.", show_default=False),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="Output .glb or .gltf (+ .bin); the extension picks the container."),
    max_angle: Optional[float] = typer.Option(None, "--max-angle", metavar="DEG",
                                              help="Rotation bound in degrees (default 0.05; off when only "
                                                   "--max-distance is given)."),
    max_distance: Optional[float] = typer.Option(None, "--max-distance", metavar="UNITS",
                                                 help="World-space bound (scene units) on virtual vertices at the "
                                                      "shell distance, through the hierarchy."),
    max_translation: Optional[float] = typer.Option(None, "--max-translation", metavar="UNITS",
                                                    help="Translation bound, Euclidean distance in scene units "
                                                         "(default 1e-4; off when only --max-distance is given)."),
    max_scale: Optional[float] = typer.Option(None, "--max-scale", metavar="RATIO",
                                              help="Scale bound, relative error per component "
                                                   "(default 1e-4; off when only --max-distance is given)."),
    max_weight: Optional[float] = typer.Option(None, "--max-weight", metavar="W",
                                               help="Morph-target weight bound, absolute (default off: "
                                                    "weights channels are written unchanged)."),
    shell_distance: Optional[float] = typer.Option(None, "--shell-distance", metavar="D",
                                                   help="Virtual-vertex distance for --max-distance (scene units); "
                                                        "default: the size of what each node moves."),
    keep_constant: bool = typer.Option(False, "--keep-constant",
                                       help="Keep constant tracks (as one key) even when they equal the rest pose."),
    compact: bool = typer.Option(False, "--compact",
                                 help="Also quantize and meshopt-compress the animation (EXT_meshopt_compression), "
                                      "at the fewest bits per channel that keep the same bounds, verified on the "
                                      "written bytes (glTF output only)."),
    report: Optional[Path] = typer.Option(None, "--report", metavar="FILE.json",
                                          help="Also write the reduction summary (JSON) here."),
    in_place: bool = typer.Option(False, "--in-place", help="Replace the input file."),
    force: bool = force_option(),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("every channel's keys and error"),
    uri_root: Optional[Path] = uri_root_option(),
    max_samples: Optional[int] = max_samples_option(),
) -> int:
    """Drop redundant keys while the dense error to the source stays within the bounds."""
    from tweenkit import ReduceOptions

    from .render import emit, messages

    opts = ReduceOptions.bounded(max_angle, max_distance, max_translation, max_scale, shell_distance, keep_constant,
                                 max_weight, compact=compact)
    done, _ = run(request([input], opts, force=force, uri_root=uri_root, max_samples=max_samples, output=output,
                          in_place=in_place, report=report), quiet)
    if report is not None:
        emit(json.dumps(done.to_dict(), indent=2), report)
    messages(summary_lines(input, done.output, done.summary, done.notes, verbose))
    return verdict(input, done.output, done.summary, verbose)
