"""Renderings of the error report (``compare``, ``resample --report``) and of ``check`` results."""
from __future__ import annotations

import io
import json
import xml.etree.ElementTree as ET
from pathlib import Path

from tweenkit.report.ranking import worst_first
from tweenkit.report.escape import command_data, command_property, markdown, xml

from .render import CsvWriter, text_console, records_json

CHANNEL_COLUMNS = ("animation", "node", "node_index", "path", "keys_in", "keys_out", "max_angle_deg",
                   "mean_angle_deg", "rms_angle_deg", "worst_time", "max_distance", "distance_time",
                   "shell_distance", "max_value_error", "max_weight_error", "mean_weight_error",
                   "rms_weight_error", "worst_target")


def _fmt(v, digits=4):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _deg(v) -> str:
    """Degrees with their sign, or "-" when nothing was measured."""
    return "-" if v is None else f"{_fmt(v)}°"


def _has_weights(data: dict) -> bool:
    return any(c.get("max_weight_error") is not None for c in data["channels"])


def _weight_summary(s: dict, name=str) -> str:
    """``max weight error 0.4 (anim / node target 1 at 0.5 s)``, or "" when no weights channel was measured;
    ``name`` escapes the names for the format."""
    if s.get("max_weight_error") is None:
        return ""
    w = s.get("worst_weight")
    where = (f" ({name(w['animation'])} / {name(w['node'])} target {w['target']} at {_fmt(w['time'])} s)"
             if w else "")
    return f"max weight error {_fmt(s['max_weight_error'])}{where}"


def report_json(data: dict) -> str:
    return records_json(data, depth=2)


def report_csv(data: dict) -> str:
    """One row per channel; a channel without a counterpart is a row of its own with only its
    names and the last column, ``unmatched``, saying which side has it and why."""
    buf = io.StringIO()
    w = CsvWriter(buf)
    w.writerow(CHANNEL_COLUMNS + ("unmatched",))
    for c in data["channels"]:
        w.writerow(["" if c[k] is None else c[k] for k in CHANNEL_COLUMNS] + [""])
    for u in data.get("unmatched") or []:
        w.writerow([u.get(k, "") if k in ("animation", "node", "path") else "" for k in CHANNEL_COLUMNS]
                   + [f"{u['side']}: {u['reason']}" + (" (ignored)" if u.get("ignored") else "")])
    for u in data.get("unmatched_animations") or []:   # an animation without a counterpart: its own row
        w.writerow([u["animation"] if k == "animation" else "" for k in CHANNEL_COLUMNS]
                   + [f"{u['side']} animation: {u['reason']}" + (" (ignored)" if u.get("ignored") else "")])
    return buf.getvalue()



def unmatched_lines(data: dict, shown: int = 10) -> list[str]:
    """Text lines for the channels without a counterpart (``data["unmatched"]``), at most ``shown``."""
    anims = [f"unmatched: {u['side']} animation {u['animation']} (#{u['index']}, {u['channels']} channel(s)): "
             f"{u['reason']}" + (" [ignored]" if u.get("ignored") else "")
             for u in data.get("unmatched_animations") or []]
    rows = data.get("unmatched") or []
    if not rows:
        return anims
    ignored = sum(bool(r.get("ignored")) for r in rows)
    head = (f"unmatched: {len(rows)} channel(s) have no counterpart and were not measured"
            + (f" ({ignored} ignored)" if ignored else ""))
    lines = [head] + [f"  {r['side']}: {r['animation']} / {r['node']} {r['path']} ({r['where']}): {r['reason']}"
                      + (" [ignored]" if r.get("ignored") else "") for r in rows[:shown]]
    if len(rows) > shown:
        lines.append(f"  … {len(rows) - shown} more; --format json lists all")
    return anims + lines


def report_markdown(data: dict) -> str:
    s = data["summary"]
    lines = ["# tweenkit error report", "",
             f"- reference: {markdown(data['reference'])}", f"- candidate: {markdown(data['candidate'])}",
             f"- channels: {s['channels']}, max angle {_deg(s['max_angle_deg'])}, "
             f"max distance {_fmt(s['max_distance'])}"
             + (f", max skinned-vertex error {_fmt(s['max_vertex_error'])}" if s.get("max_vertex_error") is not None else "")
             + (f", {_weight_summary(s, markdown)}" if _weight_summary(s) else "")]
    weights = _has_weights(data)
    head = "| animation | node | path | keys in | keys out | max ° | mean ° | rms ° | worst time (s) | max distance |"
    rule = "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"
    if weights:
        head += " max weight | mean weight | rms weight | worst target |"
        rule += "---:|---:|---:|---:|"
    lines += ["", head, rule]
    for c in worst_first(data["channels"]):
        row = (f"| {markdown(c['animation'])} | {markdown(c['node'])} | {markdown(c['path'])} | "
               f"{c['keys_in']} | {c['keys_out']} | "
               f"{_fmt(c['max_angle_deg'])} | {_fmt(c['mean_angle_deg'])} | {_fmt(c['rms_angle_deg'])} | "
               f"{_fmt(c['worst_time'])} | {_fmt(c['max_distance'])} |")
        if weights:
            row += (f" {_fmt(c.get('max_weight_error'))} | {_fmt(c.get('mean_weight_error'))} | "
                    f"{_fmt(c.get('rms_weight_error'))} | {_fmt(c.get('worst_target'))} |")
        lines.append(row)
    anims = data.get("unmatched_animations") or []
    if anims:
        lines += ["", "## Animations without a counterpart (not measured)", "",
                  "| side | animation | index | channels | why |", "|---|---|---:|---:|---|"]
        lines += [f"| {markdown(u['side'])} | {markdown(u['animation'])} | {u['index']} | {u['channels']} | "
                  f"{markdown(u['reason'])}" + (" (ignored)" if u.get("ignored") else "") + " |" for u in anims]
    unmatched = data.get("unmatched") or []
    if unmatched:
        lines += ["", "## Channels without a counterpart (not measured)", "",
                  "| side | animation | node | path | where | why |", "|---|---|---|---|---|---|"]
        lines += ["| " + " | ".join(markdown(u[k]) for k in ("side", "animation", "node", "path", "where", "reason"))
                  + (" (ignored)" if u.get("ignored") else "") + " |" for u in unmatched]
    return "\n".join(lines) + "\n"


def report_text(data: dict, top: int = 20) -> str:
    from rich.table import Table

    buf = io.StringIO()
    con = text_console(buf)
    s = data["summary"]
    con.print(f"{data['candidate']} against {data['reference']}: {s['channels']} channel(s); "
              f"max angle {_deg(s['max_angle_deg'])}"
              + (f" ({s['worst']['animation']} / {s['worst']['node']} at {_fmt(s['worst']['time'])} s)"
                 if s.get("worst") else "")
              + f"; max distance {_fmt(s['max_distance'])}"
              + (f" ({s['worst_distance']['node']} at {_fmt(s['worst_distance']['time'])} s)"
                 if s.get("worst_distance") else "")
              + (f"; max skinned-vertex error {_fmt(s['max_vertex_error'])} ({s['worst_vertex']['node']})"
                 if s.get("max_vertex_error") is not None else "")
              + (f"; {_weight_summary(s)}" if _weight_summary(s) else ""))
    table = Table(show_edge=False, pad_edge=False)
    for col, right in (("animation", False), ("node", False), ("path", False), ("keys", True), ("max °", True),
                       ("mean °", True), ("rms °", True), ("worst s", True), ("max dist", True), ("shell", True)):
        table.add_column(col, justify="right" if right else "left")
    channels = worst_first(data["channels"])
    for c in channels[:top]:
        table.add_row(c["animation"], c["node"], c["path"], f"{c['keys_in']}→{c['keys_out']}",
                      _fmt(c["max_angle_deg"]), _fmt(c["mean_angle_deg"]), _fmt(c["rms_angle_deg"]),
                      _fmt(c["worst_time"]), _fmt(c["max_distance"]), _fmt(c["shell_distance"], 3))
    con.print(table)
    if len(channels) > top:
        con.print(f"… {len(channels) - top} more channel(s); --format json/csv lists all")
    morph = sorted((c for c in data["channels"] if c.get("max_weight_error") is not None),
                   key=lambda c: (-c["max_weight_error"], c["animation_index"], c["node_index"]))
    if morph:   # a table of their own: weights are absolute values, not degrees or scene units
        con.print()
        con.print("morph-target weights (absolute), worst first")
        wt = Table(show_edge=False, pad_edge=False)
        for col, right in (("animation", False), ("node", False), ("keys", True), ("max", True), ("mean", True),
                           ("rms", True), ("target", True), ("worst s", True)):
            wt.add_column(col, justify="right" if right else "left")
        for c in morph[:top]:
            wt.add_row(c["animation"], c["node"], f"{c['keys_in']}→{c['keys_out']}", _fmt(c["max_weight_error"]),
                       _fmt(c["mean_weight_error"]), _fmt(c["rms_weight_error"]), _fmt(c["worst_target"]),
                       _fmt(c["worst_time"]))
        con.print(wt)
        if len(morph) > top:
            con.print(f"… {len(morph) - top} more weights channel(s); --format json/csv lists all")
    for line in unmatched_lines(data):
        con.print(line)
    return buf.getvalue()


REPORT_FORMATS = {"text": report_text, "json": report_json, "csv": report_csv, "markdown": report_markdown}


# check ---------------------------------------------------------------------------------------


# Each check rendering takes the results, their summary and the rules as data
# (tweenkit.rules.describe_rules for the run's configuration).


def check_json(results, summary, rules=None, verbose=False) -> str:
    return records_json({"files": [r.to_dict() for r in results], "summary": summary}, depth=4)


def _xml(parent, tag: str, text: str | None = None, **attributes) -> ET.Element:
    """A child element whose attribute values and text go through :func:`tweenkit.report.escape.xml`
    (``xml.etree`` escapes markup but writes any character, and XML 1.0 cannot carry most of C0)."""
    el = ET.SubElement(parent, tag, {k: xml(v) for k, v in attributes.items()})
    if text is not None:
        el.text = xml(text)
    return el


def _finding_line(f) -> str:
    """A finding in JUnit's text: ``[severity] CODE: message``."""
    return f"[{f.severity}] {f.code}: {f.message}"


def check_junit(results, summary, rules=None, verbose=False) -> str:
    """JUnit XML: one testcase per file and animation; failures name channel, figure and threshold."""
    suite = ET.Element("testsuite", name="tweenkit check")
    cases = failures = errors = 0
    for r in results:
        if r.status == "error":  # the findings found before the reader gave up are part of the error
            case = _xml(suite, "testcase", classname=r.file, name="(file)")
            _xml(case, "error", "\n".join([r.error or "unreadable"] + [_finding_line(f) for f in r.findings]),
                 message=r.error or "unreadable", type="InputError")
            cases += 1
            errors += 1
            continue
        groups = {a: [] for a in r.animations}
        file_level = []
        for f in r.findings:
            (groups[f.animation] if f.animation in groups else file_level).append(f)
        for name, found in [("(file)", file_level)] + list(groups.items()):
            if name == "(file)" and not found:
                continue
            case = _xml(suite, "testcase", classname=r.file, name=name)
            cases += 1
            bad = [f for f in found if f.severity == "error" or (r.status == "failed" and f.severity == "warning")]
            if bad:
                failures += 1
                _xml(case, "failure", "\n".join(map(_finding_line, bad)),
                     message=bad[0].message, type=bad[0].code)
            others = [f for f in found if f not in bad]
            if others:
                _xml(case, "system-out", "\n".join(map(_finding_line, others)))
    suite.set("tests", str(cases))
    suite.set("failures", str(failures))
    suite.set("errors", str(errors))
    ET.indent(suite)
    return ET.tostring(suite, encoding="unicode", xml_declaration=True) + "\n"


def check_text(results, summary, rules=None, verbose=False) -> str:
    """One line per file, then its errors and warnings (and with ``verbose`` its infos, which are
    otherwise only counted), then the totals. The machine formats always carry every finding."""
    buf = io.StringIO()
    con = text_console(buf)
    mark = {"passed": "PASS", "failed": "FAIL", "error": "ERROR"}
    hidden = 0
    for r in results:
        if r.status == "error":  # then the findings found before the reader gave up, as every format
            con.print(f"{mark[r.status]:5} {r.error}")
        else:
            infos = sum(f.severity == "info" for f in r.findings)
            count = f"{len(r.findings)} finding(s)" + (f", {infos} info" if infos else "")
            weight = r.summary.get("max_weight_error")
            con.print(f"{mark[r.status]:5} {r.file}: " + (
                      f"max angle {_deg(r.summary.get('max_angle_deg'))}, "
                      f"max distance {_fmt(r.summary.get('max_distance'))}, " if r.summary else "not measured, ")
                      + (f"max weight error {_fmt(weight)}, " if weight is not None else "") + count)
        for f in sorted(r.findings, key=lambda f: ("error", "warning", "info").index(f.severity)):
            if f.severity == "info" and not verbose:
                hidden += 1
                continue
            con.print(f"      {f.severity}: {f.code}: {f.message}")
    shown = f"; {hidden} info finding(s) not shown (--verbose shows them)" if hidden else ""
    con.print(f"{summary['files']} file(s): {summary['passed']} passed, {summary['failed']} failed, "
              f"{summary['errors']} error(s){shown}")
    return buf.getvalue()


def check_sarif(results, summary, rules, verbose=False) -> str:
    """SARIF 2.1.0 (:func:`tweenkit.report.sarif.sarif_log`), file URIs relative to the working folder."""
    from tweenkit.report.sarif import sarif_log

    return json.dumps(sarif_log(results, rules, Path.cwd()), indent=2)


def check_github(results, summary, rules=None, verbose=False) -> str:
    """GitHub Actions workflow commands, one per error or warning finding
    (``::error file=…,line=…,title=CODE::message``; infos as ``::notice`` with ``verbose``) and
    one per unreadable file (:func:`tweenkit.report.annotations.annotations`)."""
    from tweenkit.report.annotations import annotations

    lines = []
    for a in annotations(results, Path.cwd()):
        if a.level == "notice" and not verbose:
            continue
        props = [f"file={command_property(a.file)}"]
        if a.line is not None:
            props.append(f"line={a.line}")
        props.append(f"title={command_property(a.title)}")
        lines.append(f"::{a.level} {','.join(props)}::{command_data(a.message)}")
    return "".join(line + "\n" for line in lines)


CHECK_FORMATS = {"text": check_text, "json": check_json, "junit": check_junit, "sarif": check_sarif,
                 "github": check_github}
