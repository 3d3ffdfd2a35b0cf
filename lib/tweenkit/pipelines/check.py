"""``check``: apply the rules, resample in memory, measure, and judge each file.

Nothing is written. A file's status is one of:

* **passed**: no finding at error severity (with ``strict``, at warning
  severity either);
* **failed**: a rule at error severity fired, or a threshold was exceeded.
  A file whose JSON (or GLB) parses but whose animation data breaks the spec
  is *failed* with findings, even when tweenkit cannot resample it (then a
  ``TWEENKIT_NOT_MEASURED`` info finding says so);
* **error**: the file could not be read at all: not JSON, a truncated GLB,
  a missing or short buffer, accessor data past the end of its buffer, or an
  invalid structure no rule explains (``error`` holds the reader's one-line
  message; findings found before that are kept).

The document rules (raw JSON and decoded accessors) run on every glTF file;
the scene rules, the resample and the measurement only on files the strict
reader accepts. Thresholds become findings too, so one list says everything
that went wrong; findings come errors first.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import ClassVar

from tweenkit.errors import InputError, LimitError, TweenkitError, UsageError
from tweenkit.io import is_gltf, load
from tweenkit.io.compression.draco import fallback_note, recount_note
from tweenkit.io.gltf.document import load_document
from tweenkit.io.gltf.read import gc_paused
from tweenkit.measurement.metrics import estimated_meshes, measure
from tweenkit.report.ranking import severity_key
from tweenkit.operations.resample import ResampleOptions, resample
from tweenkit.parallel.batch import Runner, crash_message
from tweenkit.pipelines.figures import check_html_page, write_page
from tweenkit.pipelines.inputs import expand
from tweenkit.pipelines.request import Request
from tweenkit.rules import (
    ALL_RULES,
    RULES_BY_CODE,
    Finding,
    RuleConfig,
    check_codes,
    check_document,
    describe_rules,
    make_config,
    parse_severity,
    scene_findings,
    sort_findings,
    split_codes,
)
from tweenkit.pipelines.thresholds import Thresholds
from tweenkit.values import boolean, strings


def _codes(value, name: str) -> tuple[str, ...]:
    return check_codes(strings(value, name, "rule codes"), name)


@dataclass(frozen=True)
class CheckOptions(Thresholds):
    """Every knob of :func:`check_file`; :data:`CHECK_DEFAULTS` holds the defaults.

    ==============  ===================  ================================================
    knob            default              meaning
    ==============  ===================  ================================================
    resample        None                 the in-memory resample
                                         (:class:`~tweenkit.operations.resample.ResampleOptions`;
                                         :func:`options_from` gives method ``"slerp"``);
                                         ``None``: nothing is resampled or measured, only
                                         the rules run
    max_angle_deg   None                 fail a channel whose angle error exceeds this
                                         many **degrees** (0 to 180; 180 never fails);
                                         with a resample and no value: 1°
    max_distance    None                 fail above this world-space error, **scene units**
    max_weight      None                 fail above this morph-target weight error, absolute
    shell_distance  None                 virtual-vertex distance for ``max_distance``,
                                         scene units; ``None``: each node's own size
    strict          False                fail on warnings too
    ignore          ()                   rules to skip: codes or fnmatch patterns
    only            None                 apply only these rules (``None``: every rule)
    severity        ()                   ``(code or pattern, level)`` pairs, level
                                         ``error``, ``warning``, ``info`` or ``off``
    ==============  ===================  ================================================

    The thresholds are :class:`~tweenkit.pipelines.thresholds.Thresholds`' (keyword-only).
    A threshold of ``None`` is not checked. The thresholds (and ``shell_distance``) judge the
    error of the in-memory resample, so they need one: without ``resample`` they are a
    UsageError (a CI step that sets ``--max-angle`` and no ``--fps`` would otherwise pass
    without measuring anything).
    """

    resample: ResampleOptions | None = None
    strict: bool = False
    ignore: tuple = ()
    only: tuple | None = None
    severity: tuple = ()

    #: How each field is validated (:func:`tweenkit.values.validated`; ``resample`` by its own).
    CHECKS: ClassVar[dict] = {
        **Thresholds.CHECKS,
        "strict": boolean,
        "ignore": _codes,
        "only": _codes,
        "severity": parse_severity,
    }

    def validated(self):
        """The options as used (:func:`tweenkit.values.validated`); a threshold without a
        resample is a UsageError, and a resample without ``max_angle_deg`` judges at
        :data:`DEFAULT_MAX_ANGLE_DEG`. A threshold that is set keeps its rule whatever
        ``only`` says (``only = ["ANIMATION_*"]`` beside ``max-distance`` in one table must not
        turn the limit off unseen); ``ignore`` or ``severity … off`` still can, by its name."""
        opts = super().validated()
        if opts.only is not None:
            kept = [code for name, code in THRESHOLD_RULES.items() if getattr(opts, name) is not None]
            opts = replace(opts, only=tuple(dict.fromkeys(opts.only + tuple(kept))))
        if opts.resample is None:
            alone = [f"`{n}`" for n in MEASURED_FIELDS if getattr(opts, n) is not None]
            if alone:
                raise UsageError(f"{', '.join(alone)}: a threshold on the resampling error needs a target "
                                 "rate; give `fps` too (without one, check only applies the rules)")
            return opts
        return opts if opts.max_angle_deg is not None else replace(opts, max_angle_deg=DEFAULT_MAX_ANGLE_DEG)

    def rules(self) -> RuleConfig:
        """The validated rule configuration (UsageError on an unknown code or level)."""
        return make_config(self.ignore or None, self.only, self.severity or None)

    def described_rules(self) -> list[dict]:
        """Every rule as data under these options (:func:`tweenkit.rules.describe_rules`): code,
        default and effective severity, scope, validator or not, description."""
        return describe_rules(self.rules())



CHECK_DEFAULTS = CheckOptions()

#: The angle threshold of a check that resamples and sets none, degrees.
DEFAULT_MAX_ANGLE_DEG = 1.0

#: Each threshold -> the rule its failures are findings of (kept beside ``only``).
THRESHOLD_RULES = {"max_angle_deg": "TWEENKIT_MAX_ANGLE_EXCEEDED", "max_distance": "TWEENKIT_MAX_DISTANCE_EXCEEDED",
                   "max_weight": "TWEENKIT_MAX_WEIGHT_EXCEEDED"}

#: The CheckOptions fields that only mean something with a resample (:meth:`CheckOptions.validated`).
MEASURED_FIELDS = ("max_angle_deg", "max_distance", "max_weight", "shell_distance")

#: The in-memory resample of a check given a rate: ResampleOptions' defaults but for the method
#: (slerp: the shortest path, what an engine plays; ``auto`` would follow CUBICSPLINE tangents).
CHECK_RESAMPLE = ResampleOptions(method="slerp")

#: ``[tool.tweenkit]`` keys and ``check``'s flags, spelled as the CLI spells them (README), ->
#: the CheckOptions field each sets (``resample.fps``: the field of the nested ResampleOptions).
SETTINGS = {
    "fps": "resample.fps", "method": "resample.method", "euler_order": "resample.euler_order",
    "max_angle": "max_angle_deg", "max_distance": "max_distance", "max_weight": "max_weight",
    "shell_distance": "shell_distance", "strict": "strict",
    "ignore": "ignore", "only": "only", "severity": "severity",
}


def _field_check(path: str):
    outer, _, name = path.rpartition(".")
    return (type(CHECK_RESAMPLE) if outer else CheckOptions).CHECKS[name]


#: How each setting is validated: the check of the field it sets, ``check(value, name)``
#: returning the value as used or raising BadValue (:mod:`tweenkit.values`). The one rule per
#: setting, whether it comes from a flag, the library or ``[tool.tweenkit]``
#: (:mod:`tweenkit.pipelines.config`).
FIELD_CHECKS = {key: _field_check(path) for key, path in SETTINGS.items()}

#: CheckOptions fields that name rules (not numbers).
RULE_FIELDS = ("ignore", "only", "severity")


def options_from(config: dict, given: dict) -> CheckOptions:
    """CheckOptions from ``[tool.tweenkit]`` values (``config``, as :func:`tweenkit.pipelines.config.load_defaults`
    returns them) and command-line values (``given``; None means "not given"), both keyed by
    :data:`SETTINGS`; what neither gives is :data:`CHECK_DEFAULTS`'.

    The command line wins: a given ``ignore`` or ``only`` replaces the configured
    one; ``severity`` entries are merged, the command line's last. The rule
    fields take what the CLI options give (``"A,B"`` strings, lists, or
    ``CODE=LEVEL`` strings) and are validated here (UsageError).
    """

    top, nested = {}, {}
    for key, path in SETTINGS.items():
        if key in RULE_FIELDS:
            continue
        v = given.get(key)
        v = v if v is not None else config.get(key)
        if v is not None:
            outer, _, name = path.rpartition(".")
            (nested.setdefault(outer, {}) if outer else top)[name] = v
    ignore = given.get("ignore") if given.get("ignore") is not None else config.get("ignore")
    only = given.get("only") if given.get("only") is not None else config.get("only")
    severity = parse_severity(config.get("severity"), "tool.tweenkit.severity") + \
        parse_severity(given.get("severity"))
    resample = nested.get("resample", {})
    if resample and resample.get("fps") is None:
        raise UsageError(f"{', '.join(f'`{k}`' for k in resample)}: shapes the resample, which needs a "
                         "target rate; give `fps` too (without one, check only applies the rules)")
    top["resample"] = replace(CHECK_RESAMPLE, **resample) if resample else None
    opts = replace(CHECK_DEFAULTS, **top,
                   ignore=split_codes(ignore), only=split_codes(only) if only is not None else None,
                   severity=severity)
    return opts.validated()  # now: a bad value or code is a usage error before any file is read


@dataclass
class FileResult:
    file: str
    status: str
    error: str | None = None
    findings: list[Finding] = field(default_factory=list)
    channels: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    animations: list[str] = field(default_factory=list)
    #: Draco meshes measured from POSITION min/max (no DracoPy); the CLI adds them up in one note
    estimated_meshes: int = 0
    #: Draco primitives measured with a decoded vertex count not their accessors' (one note for all)
    recounted: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"file": self.file, "status": self.status, "error": self.error,
                "findings": [f.to_dict() for f in self.findings], "channels": self.channels}


def _threshold_findings(report, opts: CheckOptions, config: RuleConfig) -> list[Finding]:
    out = []
    angle, dist, weight = (RULES_BY_CODE[THRESHOLD_RULES[k]] for k in ("max_angle_deg", "max_distance", "max_weight"))

    def where(c) -> str:   # formatted for the few channels over a threshold only
        return f"{report.reference}: {c.animation} / {c.node} {c.path}"

    # The error judged is that of a resample the user chose: each failure says which one.
    how = f" (resampled to {opts.resample.fps:g} fps, {opts.resample.method})"

    # Worst channel first (the ranking every report shows), so the first threshold finding of an
    # animation (JUnit's failure message) names its worst channel.
    for c in sorted(report.channels, key=lambda c: severity_key(vars(c))):
        if opts.max_angle_deg is not None and c.max_angle_deg is not None and c.max_angle_deg > opts.max_angle_deg:
            out.append(angle.finding(f"{where(c)}: {c.max_angle_deg:.4g}° at {c.worst_time:g} s exceeds "
                                     f"`max_angle_deg` {opts.max_angle_deg:g}°{how}",
                                     animation=c.animation, node=c.node, time=c.worst_time))
        if opts.max_distance is not None and c.max_distance > opts.max_distance and c.path == "rotation":
            out.append(dist.finding(f"{where(c)}: {c.max_distance:.4g} units at {c.distance_time:g} s (shell "
                                    f"{c.shell_distance:g}) exceeds `max_distance` {opts.max_distance:g}{how}",
                                    animation=c.animation, node=c.node, time=c.distance_time))
        if opts.max_weight is not None and c.max_weight_error is not None and c.max_weight_error > opts.max_weight:
            out.append(weight.finding(f"{where(c)}: {c.max_weight_error:.4g} (morph target {c.worst_target}) at "
                                      f"{c.worst_time:g} s exceeds `max_weight` {opts.max_weight:g}{how}",
                                      animation=c.animation, node=c.node, time=c.worst_time))
    return config.apply(out)


def _labels(raw: dict) -> list[str]:
    anims = raw.get("animations") if isinstance(raw, dict) else None
    out = []
    for i, a in enumerate(anims if isinstance(anims, list) else []):
        name = a.get("name") if isinstance(a, dict) else None
        out.append(name if isinstance(name, str) and name else f"animation_{i}")
    return out


def _status(findings, strict: bool) -> str:
    failing = {"error", "warning"} if strict else {"error"}
    return "failed" if any(f.severity in failing for f in findings) else "passed"


def check_file(path, options: CheckOptions = CHECK_DEFAULTS, config: RuleConfig | None = None) -> FileResult:
    """Judge one file; never raises for a bad input (it becomes ``status="error"``).

    ``config`` overrides ``options.rules()`` (pass it when judging many files).

    The cyclic garbage collector is paused for the file (see
    :func:`tweenkit.io.gltf.read.gc_paused`): a file's rules, resample and
    measurement build many short-lived containers, and the collector walked the
    survivors again and again for nothing to free.
    """

    options = options.validated()  # the thresholds as judged (the 1° default, the rules `only` keeps)
    with gc_paused():
        return _check_file(Path(path), options, options.rules() if config is None else config)


def _check_file(path: Path, options: CheckOptions, config: RuleConfig) -> FileResult:

    scene, refusal = None, None
    fps = options.resample.fps if options.resample is not None else None  # rules on key spacing use it
    try:
        scene = load(path)
    except LimitError as exc:   # too much work, not a spec error: no rule explains it
        return FileResult(str(path), "error", str(exc))
    except InputError as exc:
        refusal = exc
    except TweenkitError as exc:
        return FileResult(str(path), "error", f"{path}: {exc}")
    findings: list[Finding] = []
    labels = [a.label for a in scene.animations] if scene is not None else []
    if (scene.format == "gltf") if scene is not None else is_gltf(path):
        doc = scene.document if scene is not None else None
        if doc is None:
            try:
                doc = load_document(path)
            except InputError:
                return FileResult(str(path), "error", str(refusal))  # unreadable: the reader's own message
            labels = _labels(doc.raw)
        findings, unreadable = check_document(doc, config, fps)
        if unreadable is not None:
            return FileResult(str(path), "error", str(unreadable), sort_findings(findings), animations=labels)
    if scene is None:
        if not any(f.severity == "error" for f in findings):
            return FileResult(str(path), "error", str(refusal), sort_findings(findings), animations=labels)
        note = RULES_BY_CODE["TWEENKIT_NOT_MEASURED"].finding(
            f"{path}: {refusal.where or '/'}: not resampled or measured, the reader refuses it: "
            f"{refusal.message}",
            pointer=refusal.where)
        findings = sort_findings(findings + config.apply([note]))
        return FileResult(str(path), _status(findings, options.strict), None, findings, animations=labels)
    findings += scene_findings(scene, config, fps)
    if options.resample is None:  # no target rate: the rules are the whole check
        findings = sort_findings(findings)
        return FileResult(str(path), _status(findings, options.strict), None, findings, animations=labels)
    try:
        new, _ = resample(scene, options.resample, summary=False)
        # check thresholds angles and shell distances; the skinned-vertex figure (the costliest
        # measurement, per vertex) belongs to compare and resample --report.
        report = measure(scene, new, shell_distance=options.shell_distance, fps=fps,
                         method=options.resample.method, skinned=False, world=options.max_distance is not None)
    except InputError as exc:
        return FileResult(str(path), "error", str(exc), sort_findings(findings), animations=labels)
    except TweenkitError as exc:
        return FileResult(str(path), "error", f"{path}: {exc}", sort_findings(findings), animations=labels)
    findings = sort_findings(findings + _threshold_findings(report, options, config))
    data = report.to_dict()
    return FileResult(str(path), _status(findings, options.strict), None, findings, data["channels"],
                      data["summary"], labels, estimated_meshes(scene),
                      list(getattr(scene.document, "draco_recounted", None) or []))


def check_files(paths, options: CheckOptions = CHECK_DEFAULTS, errors=(), *, runner=None,
                progress=None) -> list[FileResult]:
    """Judge many files; the results sorted by path. ``errors`` are inputs that named no file
    (:func:`tweenkit.pipelines.inputs.expand`'s missing ones). ``runner`` (a
    :class:`tweenkit.parallel.batch.Runner`, default: this process) does the per-file work;
    the rule configuration is validated once for the batch. A file whose work crashed is an
    ``"error"`` result saying so."""

    work = partial(check_file, options=options, config=options.rules())

    def crashed(item, exc):
        return FileResult(str(item), "error", crash_message(item, exc))

    if runner is None:
        with Runner() as own:
            ran = own.map(work, list(paths), progress=progress, on_error=crashed)
    else:
        ran = runner.map(work, list(paths), progress=progress, on_error=crashed)
    results = [FileResult(e.file, "error", str(e)) for e in errors] + ran
    return sorted(results, key=lambda r: r.file)


@dataclass
class CheckBatch:
    """What ``tweenkit check`` produced: the results (by path), their summary, the HTML page
    written (or None), the run's notes (one line each), the number of files judged and how
    the batch ran (:class:`~tweenkit.parallel.batch.BatchStats`)."""

    results: list[FileResult]
    summary: dict
    page: Path | None = None
    notes: list[str] = field(default_factory=list)
    files: int = 0
    stats: object = None


def run(request: Request, progress=None) -> CheckBatch:
    """The check pipeline (:func:`tweenkit.pipelines.request.run`): every file the inputs name
    (:func:`tweenkit.pipelines.inputs.expand`) judged under the request's :class:`CheckOptions`
    (validated, the in-memory resample's too, before any file is read) by
    :func:`check_files` on the request's runner, and with ``html`` the page of the
    ``plot_top`` worst channels written there. ``progress(stage)``: a progress task for
    ``"check"`` and ``"plots"``, or None. The results keep the library's messages; the page
    shows them in the request's ``wording``."""
    options = request.options
    task = progress or (lambda stage: None)
    with request.runner() as runner:
        files, missing = expand(request.inputs)
        request.guard(sources=files)
        results = check_files(files, options, missing, runner=runner,
                              progress=task("check") if len(files) >= 2 else None)
        summary = summarize(results)
        batch = CheckBatch(results, summary, files=len(files), stats=runner.stats)
        if request.html is not None:
            page = check_html_page(results, summary, options, runner,
                                   plot_top=request.plot_top,
                                   progress=task("plots"), wording=request.wording)
            batch.page = write_page(page, request.html)
    estimated = [r.estimated_meshes for r in results if r.estimated_meshes]
    if estimated:
        batch.notes.append(fallback_note(sum(estimated), len(estimated)))
    recounted = [x for r in results for x in r.recounted]
    if recounted:
        batch.notes.append(recount_note(recounted))
    return batch


def summarize(results: list[FileResult]) -> dict:
    """Counts by status and the worst figures over the files: ``max_angle_deg`` (degrees) and
    ``max_weight_error`` (absolute weight units), each None when no file measured one."""
    def worst(name):
        values = [r.summary.get(name) for r in results if r.summary]
        return max((v for v in values if v is not None), default=None)

    return {"files": len(results),
            "passed": sum(r.status == "passed" for r in results),
            "failed": sum(r.status == "failed" for r in results),
            "errors": sum(r.status == "error" for r in results),
            "max_angle_deg": worst("max_angle_deg"),
            "max_weight_error": worst("max_weight_error")}


__all__ = ["ALL_RULES", "CHECK_DEFAULTS", "CheckBatch", "CheckOptions", "FileResult", "run",
           "check_file", "check_files",
           "options_from", "summarize"]
