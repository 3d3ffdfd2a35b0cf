"""The body of ``tweenkit resample``: one request of the resample pipeline from the parsed
command line, and what came back rendered (the summary line and notes of one file and its
``--report``, or a line per file of a tree and a total).

:func:`execute` takes the command's parameters by name, as :func:`tweenkit_cli.resample_cmd.resample`
declares them (Typer's parse) or as :mod:`tweenkit_cli.plain` parses the plain form; it
imports no typer, so the plain form starts without it.
"""
from __future__ import annotations

from . import exits
from .options import request, run
from .render import error, messages


def execute(p: dict) -> int:
    """Run ``tweenkit resample`` on the parameters ``p`` (names and defaults of
    :func:`tweenkit_cli.resample_cmd.resample`); returns the exit code."""
    from tweenkit import ResampledTree, ResampleJob, ResampleOptions, UsageError

    from .flags import given

    if p["max_angle"] is not None and not p["reduce_keys"]:
        raise UsageError("--max-angle applies to --reduce; give --reduce too")
    method, order, animation = p["method"], p["euler_order"], p["animation"]
    options = given(ResampleOptions, fps=p["fps"], method=method and method.value,
                    euler_order=order and order.value, animations=tuple(animation) if animation else None)
    reduce = None
    if p["reduce_keys"]:
        from tweenkit import ReduceOptions  # only then: a plain resample starts without reduce's imports

        reduce = ReduceOptions.bounded(p["max_angle"], animations=options.animations)
    job = ResampleJob(options, reduce=reduce, shell_distance=p["shell_distance"], write_orient=p["write_orient"],
                      flatten=p["flatten"], suffix=p["suffix"])
    done, bars = run(request(p["inputs"], job, force=p["force"], uri_root=p["uri_root"],
                             max_samples=p["max_samples"], output=p["output"], in_place=p["in_place"],
                             report=p["report"], jobs=p["jobs"], scheduler=p["dask_scheduler"]), p["quiet"])
    if isinstance(done, ResampledTree):
        return tree_verdict(done, reduce, bars.enabled)
    from .render import emit, resample_summary

    source = p["inputs"][0]
    target = source if p["in_place"] else p["output"]
    if done.report is not None:
        from .render_report import report_json

        emit(report_json(done.report.to_dict()), p["report"])
    resample_summary(source, target, done.summary, done.written)
    if done.reduced is not None:
        from .reduce_cmd import summary_lines, verdict

        messages(summary_lines(source, target, done.reduced, list(done.reduced.notes), p["verbose"]))
        return verdict(source, target, done.reduced, p["verbose"])
    return exits.OK


def tree_verdict(done, reduce, shown: bool) -> int:
    """The lines of a tree resample (:class:`tweenkit.pipelines.resample.ResampledTree`) on stderr:
    the single-file summary line (and its notes) per file, an error line per bad file and a total;
    exit 2 when any file failed, else 1 when a reduction missed its bound, else 0."""
    bad, missed = 0, []
    for r in done.results:
        if r.status != "ok":
            bad += 1
            error(r.message)
            continue
        if r.bound_met is False:
            missed.append(str(r.input))
        reduced = "" if r.reduced_keys is None else f", reduced to {r.reduced_keys} keys"
        messages([f"{r.input} -> {r.output}: {r.animations} animation(s), {r.channels} channel(s) at "
                  f"{r.fps:g} fps (--method {r.method}), {r.keys_in} keys in, {r.keys_out} keys out{reduced}",
                  *[f"note: {n}" for n in r.notes]])
    stats = done.stats
    messages([f"resample: {len(done.results) - bad} of {len(done.results)} file(s) written below {done.output}"
              + (f", {bad} error(s)" if bad else "")
              + (f" in {stats.elapsed:.1f} s {stats.where}" if shown else "")])
    if bad:
        return exits.USAGE  # each bad file's error line says why
    if missed:
        return exits.failed(f"the reduction did not meet --max-angle {reduce.max_angle_deg:g}° on "
                            f"every channel of {len(missed)} file(s): {exits.listed(missed)} (see `tweenkit reduce`)")
    return exits.OK
