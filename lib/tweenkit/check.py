"""``check``: resample in memory, measure, apply the rules, and judge each file.

Nothing is written. A file *passes* when no finding is at error severity
(with ``strict``, at warning severity either); it *fails* otherwise; it is an
*error* when it cannot be read. Thresholds become findings too, so one list
says everything that went wrong.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError, TweenkitError
from .metrics import measure
from .resampling import ResampleOptions, resample
from .rules import Finding, check_scene


@dataclass(frozen=True)
class CheckOptions:
    """fps and method of the in-memory resample; thresholds in degrees and scene
    units (``None``: not checked); ``strict`` fails on warnings too."""

    fps: float = 30.0
    method: str = "slerp"
    euler_order: str = "XYZ"
    max_angle: float | None = 1.0
    max_distance: float | None = None
    shell_distance: float | None = None
    strict: bool = False


CHECK_DEFAULTS = CheckOptions()


@dataclass
class FileResult:
    file: str
    status: str
    error: str | None = None
    findings: list[Finding] = field(default_factory=list)
    channels: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    animations: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"file": self.file, "status": self.status, "error": self.error,
                "findings": [f.to_dict() for f in self.findings], "channels": self.channels}


def _threshold_findings(report, opts: CheckOptions) -> list[Finding]:
    out = []
    for c in report.channels:
        where = f"{c.animation} / {c.node} {c.path}"
        if opts.max_angle is not None and c.max_angle_deg is not None and c.max_angle_deg > opts.max_angle:
            out.append(Finding("TWEENKIT_MAX_ANGLE_EXCEEDED", "error",
                               f"{where}: {c.max_angle_deg:.4g}° at {c.worst_time:g} s exceeds "
                               f"--max-angle {opts.max_angle:g}°",
                               animation=c.animation, node=c.node, time=c.worst_time))
        if opts.max_distance is not None and c.max_distance > opts.max_distance and c.path == "rotation":
            out.append(Finding("TWEENKIT_MAX_DISTANCE_EXCEEDED", "error",
                               f"{where}: {c.max_distance:.4g} units at {c.distance_time:g} s (shell "
                               f"{c.shell_distance:g}) exceeds --max-distance {opts.max_distance:g}",
                               animation=c.animation, node=c.node, time=c.distance_time))
    return out


def check_file(path, options: CheckOptions = CHECK_DEFAULTS) -> FileResult:
    """Judge one file; never raises for a bad input (it becomes ``status="error"``)."""
    from .io import load

    path = Path(path)
    try:
        scene = load(path)
        findings = check_scene(scene)
        new, _ = resample(scene, ResampleOptions(fps=options.fps, method=options.method,
                                                 euler_order=options.euler_order))
        report = measure(scene, new, shell_distance=options.shell_distance, fps=options.fps,
                         method=options.method)
    except InputError as exc:
        return FileResult(str(path), "error", str(exc))
    except TweenkitError as exc:
        return FileResult(str(path), "error", f"{path}: {exc}")
    findings += _threshold_findings(report, options)
    failing = {"error", "warning"} if options.strict else {"error"}
    status = "failed" if any(f.severity in failing for f in findings) else "passed"
    data = report.to_dict()
    return FileResult(str(path), status, None, findings, data["channels"], data["summary"],
                      [a.label for a in scene.animations])


def check_files(paths, options: CheckOptions = CHECK_DEFAULTS, errors=()) -> list[FileResult]:
    """Judge many files (sorted by path); ``errors`` are inputs that named no file."""
    results = [FileResult(e.file, "error", str(e)) for e in errors]
    results += [check_file(p, options) for p in paths]
    return sorted(results, key=lambda r: r.file)


def summarize(results: list[FileResult]) -> dict:
    angles = [r.summary.get("max_angle_deg", 0.0) for r in results if r.summary]
    return {"files": len(results),
            "passed": sum(r.status == "passed" for r in results),
            "failed": sum(r.status == "failed" for r in results),
            "errors": sum(r.status == "error" for r in results),
            "max_angle_deg": max(angles, default=0.0)}


def exit_code(results: list[FileResult]) -> int:
    """Worst over files: 2 if any could not be read, 1 if any failed, else 0."""
    if any(r.status == "error" for r in results):
        return 2
    return 1 if any(r.status == "failed" for r in results) else 0
