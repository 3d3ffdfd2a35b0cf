"""The self-contained HTML page of ``check``, ``compare`` and ``gimbal`` results: page assembly only.

The page needs no network: the style sheet is inline, there is no script,
and every plot is embedded (a base64 PNG, or inline SVG). It has

* a summary of the run (what was asked, the totals, and how long it took);
* a table with one row per file;
* plots of the *worst* channels, worst first (``plot_top``, default
  :data:`tweenkit.report.ranking.DEFAULT_PLOT_TOP`);
* a table of every channel, worst first, linking to its plot when it has one
  (so 1,000 channels make 20 plots and one table).

Data flow: this module renders data and computes nothing. The report data of
a command (``check``'s file results, ``compare``'s report, ``gimbal``'s
findings) is ranked by :mod:`.ranking`, the same ranking
that chose which channels the pipeline plotted; the plots arrive drawn, as
HTML fragments keyed by channel (the pipelines compute their curves,
:mod:`tweenkit.measurement.plot_curves`, and draw them with
:mod:`tweenkit.report.figure`, on the batch's workers:
:mod:`tweenkit.pipelines.figures`). :func:`check_page`, :func:`compare_page`
and :func:`gimbal_page` assemble the page; writing it is the caller's job.

Conventions: degrees and seconds on the page; Euler order ``XYZ`` means X
first about fixed axes (``R = Rz·Ry·Rx``); for order ``ABC`` the lock is at
``B = ±90°``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from tweenkit import __version__
from tweenkit.report.ranking import (
    DEFAULT_PLOT_TOP,
    check_ranking,
    gimbal_ranking,
    plot_channels_compare,
    plot_keys_check,
    plot_keys_gimbal,
    worst_first,
)
from tweenkit.report.escape import Html
from tweenkit.report.escape import html as escape_html
from tweenkit.report.figure import unavailable


#: A table stops after this many rows (the JSON and CSV reports list everything).
TABLE_MAX_ROWS = 5000


# the page ----------------------------------------------------------------------------------

_CSS = """
:root { color-scheme: light; --fg: #1d2125; --muted: #5f6b76; --line: #d8dee4; --bg-alt: #f6f8fa;
        --ok: #1a7f37; --bad: #cf222e; --err: #8250df; --warn: #9a6700; }
* { box-sizing: border-box; }
body { margin: 0 auto; max-width: 1500px; padding: 24px 32px 64px; font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto,
       "Helvetica Neue", Arial, sans-serif; color: var(--fg); background: #fff; }
h1 { font-size: 22px; margin: 0 0 4px; } h2 { font-size: 17px; margin: 32px 0 8px;
     border-bottom: 1px solid var(--line); padding-bottom: 4px; }
p.sub, p.note { color: var(--muted); margin: 4px 0; }
dl.summary { display: grid; grid-template-columns: max-content auto; gap: 2px 16px; margin: 12px 0; }
dl.summary dt { color: var(--muted); } dl.summary dd { margin: 0; font-variant-numeric: tabular-nums; }
table { border-collapse: collapse; width: 100%; font-size: 12.5px; }
th, td { border-bottom: 1px solid var(--line); padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: var(--bg-alt); position: sticky; top: 0; font-weight: 600; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tbody tr:nth-child(even) { background: #fbfcfd; }
td.file { overflow-wrap: anywhere; min-width: 16em; }
nav.toc { margin: 8px 0 0; font-size: 13px; } nav.toc a { margin-right: 14px; }
.badge { display: inline-block; padding: 0 6px; border-radius: 8px; font-size: 11.5px; font-weight: 600;
         color: #fff; }
.passed, .ok { background: var(--ok); } .failed, .flagged { background: var(--bad); }
.error { background: var(--err); } .warning { background: var(--warn); } .info { background: var(--muted); }
.scroll { overflow-x: auto; }
.plots { display: flex; flex-direction: column; gap: 24px; }
figure.plot { margin: 0; border: 1px solid var(--line); border-radius: 6px; padding: 8px 12px; max-width: 820px; }
figure.plot figcaption { font-size: 13px; margin-bottom: 6px; }
figure.plot figcaption .rank { font-weight: 700; margin-right: 6px; }
.plot-img { display: block; max-width: 100%; height: auto; }
p.plot-error { color: var(--bad); }
"""


def _worded(wording):
    """``wording`` applied to a message that is there (an error may be None)."""
    if wording is None:
        return lambda text: text
    return lambda text: text if text is None else wording(text)


def _e(x) -> Html:
    """``x`` as HTML text (:func:`tweenkit.report.escape.html`); :class:`Html` passes as it is."""
    return escape_html(x)


def _num(v, digits: int = 4) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        return f"{float(v):.{digits}g}"
    except (TypeError, ValueError):
        return _e(v)


def _namer(files):
    """``(folder, name)``: the folder all ``files`` share (or ``""``), and a function giving a file's
    HTML relative to it (the full path in its tooltip)."""

    files = [str(f) for f in files]
    root = ""
    try:
        if files:
            root = os.path.commonpath([os.path.dirname(f) or "." for f in files])
    except ValueError:  # absolute and relative paths mixed
        root = ""
    if root in (".", os.sep):
        root = ""

    def name(f) -> str:
        f = str(f)
        rel = os.path.relpath(f, root) if root and not os.path.relpath(f, root).startswith("..") else f
        return Html(f'<span title="{_e(f)}">{_e(rel)}</span>') if rel != f else _e(f)

    return root, name


def _angle(v) -> str:
    """An angle with its degree sign, or "–" alone when nothing was measured."""
    return "–" if v is None else f"{_num(v)}°"


#: The weight columns of a channel table (absolute morph-target weights; "–" on other paths).
WEIGHT_COLUMNS = ("max_weight_error", "mean_weight_error", "rms_weight_error", "worst_target")


def _weight_cells(c: dict) -> list[str]:
    return [_num(c.get(k)) for k in WEIGHT_COLUMNS]


def _weight_headers() -> list:
    return [Column("max weight", True), Column("mean weight", True), Column("rms weight", True),
            Column("target", True)]


def _worst_weight(s: dict) -> str:
    """The summary's worst weights channel, or "–"."""
    w = s.get("worst_weight")
    if s.get("max_weight_error") is None or not w:
        return "–"
    return _e(f"{_num(s['max_weight_error'])} ({w['animation']} / {w['node']} target {w['target']} "
              f"at {_num(w['time'])} s)")


def _deg(v) -> str:
    """Degrees for people (as the text report): whole degrees from 10° up, else two decimals."""
    if v is None:
        return "–"
    v = float(v)
    return f"{v:.0f}" if abs(v) >= 10 else f"{v:.2f}"


def _badge(status: str) -> Html:
    return Html(f'<span class="badge {_e(status)}">{_e(status)}</span>')


@dataclass
class Column:
    title: str
    numeric: bool = False


def table(columns, rows, *, css: str = "", max_rows: int = TABLE_MAX_ROWS, more: str = "") -> str:
    """An HTML table; ``rows`` are lists of cells: text, escaped here, or :class:`Html` (markup
    tweenkit built, taken as it is). Rows past ``max_rows`` are left out with a note (``more`` says
    where to find them)."""
    cols = [c if isinstance(c, Column) else Column(c) for c in columns]
    head = "".join(f'<th class="num">{_e(c.title)}</th>' if c.numeric else f"<th>{_e(c.title)}</th>" for c in cols)
    body = []
    rows = list(rows)
    for r in rows[:max_rows]:
        cells = []
        for c, v in zip(cols, r):
            v = _e(v)
            cls = "num" if c.numeric else ("file" if c.title in ("file", "reference", "candidate") else "")
            cells.append(f'<td class="{cls}">{v}</td>' if cls else f"<td>{v}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    note = ""
    if len(rows) > max_rows:
        note = f'<p class="note">… {len(rows) - max_rows} more row(s) not shown{"; " + _e(more) if more else ""}.</p>'
    return (f'<div class="scroll"><table class="{_e(css)}"><thead><tr>{head}</tr></thead><tbody>'
            + "".join(body) + "</tbody></table></div>" + note)


def _summary(items) -> str:
    """``items``: ``(term, value)``, the value text or :class:`Html` (as :func:`table`'s cells)."""
    return '<dl class="summary">' + "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in items) + "</dl>"


def _stats_text(stats) -> str:
    if stats is None:
        return "–"
    if hasattr(stats, "where"):
        return _e(f"{stats.elapsed:.1f} s {stats.where}")
    return _e(stats)


def page(title: str, subtitle: str, summary_items, sections) -> str:
    """The whole document: a title, a summary list and ``(heading, html)`` sections."""

    shown = [(h, body) for h, body in sections if body]
    ids = [f"s{n}" for n in range(1, len(shown) + 1)]
    parts = [f'<section id="{i}"><h2>{_e(h)}</h2>{body}</section>' for i, (h, body) in zip(ids, shown)]
    toc = '<nav class="toc">' + "".join(f'<a href="#{i}">{_e(h)}</a>' for i, (h, _) in zip(ids, shown)) + "</nav>"
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<meta name=\"generator\" content=\"tweenkit {_e(__version__)}\">"
            f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>"
            f"<header><h1>{_e(title)}</h1><p class=\"sub\">{_e(subtitle)}</p>{_summary(summary_items)}{toc}</header>"
            + "".join(parts) + "</body></html>\n")


def _plot_section(entries) -> str:
    """``entries``: ``(anchor, caption_html, fragment)``."""
    if not entries:
        return ""
    figs = [f'<figure class="plot" id="{_e(a)}"><figcaption>{cap}</figcaption>{frag}</figure>'
            for a, cap, frag in entries]
    return '<div class="plots">' + "".join(figs) + "</div>"


def _plot_link(anchor: str | None) -> Html:
    return Html(f'<a href="#{_e(anchor)}">plot</a>' if anchor else "")


# check -------------------------------------------------------------------------------------


def check_page(results, summary: dict, figures: dict | None = None, *, plot_top: int = DEFAULT_PLOT_TOP,
               options=None, stats=None, wording=None) -> str:
    """The page of a ``check`` batch. ``figures``: ``{(file, animation_index, node_index): fragment}``
    (from :func:`tweenkit.pipelines.figures.check_figures`); channels without one are in the table only.
    ``wording(message)``: how the page shows error and finding messages (the CLI names its flags
    where the library names fields); the results are left as they are."""
    figures = figures or {}
    say = _worded(wording)
    ranking = check_ranking(results)
    keys = plot_keys_check(ranking, plot_top)
    anchors = {k[:3]: f"plot-{n}" for n, k in enumerate(keys, 1)}
    opts = ""
    if options is not None and options.resample is None:
        opts = "rules only (no --fps: nothing resampled)" + (" --strict" if options.strict else "")
    elif options is not None:
        opts = (f"--fps {options.resample.fps:g} --method {options.resample.method} --max-angle "
                f"{'off' if options.max_angle_deg is None else format(options.max_angle_deg, 'g')}"
                + (f" --max-distance {options.max_distance:g}" if options.max_distance is not None else "")
                + (f" --max-weight {options.max_weight:g}" if getattr(options, "max_weight", None) is not None else "")
                + (" --strict" if options.strict else ""))
    root, name = _namer([r.file for r in results])
    items = [("files", f"{summary['files']}: {summary['passed']} passed, {summary['failed']} failed, "
                       f"{summary['errors']} error(s)")] + ([("folder", _e(root))] if root else []) + [
             ("max angle error", _angle(summary.get("max_angle_deg"))),
             ("max weight error", _num(summary.get("max_weight_error"))),
             ("channels", str(len(ranking))), ("settings", _e(opts) or "–"), ("run", _stats_text(stats))]
    file_rows = []
    for r in results:
        s = r.summary or {}
        rot = [c for c in r.channels if c["path"] == "rotation"]
        worst = s.get("worst")
        errs = sum(f.severity == "error" for f in r.findings)
        warns = sum(f.severity == "warning" for f in r.findings)
        file_rows.append([name(r.file), _badge(r.status), str(len(r.animations)), str(len(r.channels)), str(len(rot)),
                          _num(s.get("max_angle_deg")),
                          _e(f"{worst['animation']} / {worst['node']} at {_num(worst['time'])} s") if worst else "–",
                          _num(s.get("max_distance")), _num(s.get("max_weight_error")), f"{errs} / {warns}",
                          _e(say(r.error) or "")])
    files_html = table(["file", "status", "animations", Column("channels", True), Column("rotations", True),
                        Column("max °", True), "worst", Column("max distance", True), Column("max weight", True),
                        Column("errors / warnings", True), "error"], file_rows, css="files")
    finding_rows = [[name(r.file), _badge(f.severity), _e(f.code), _e(say(f.message))]
                    for r in results for f in r.findings]
    findings_html = table(["file", "severity", "code", "message"], finding_rows, css="findings",
                          more="--format json lists them all") if finding_rows else ""
    entries = []
    for n, k in enumerate(keys, 1):
        f, c = next((f, c) for f, c in ranking if (f, c["animation_index"], c["node_index"]) == k[:3]
                    and c["path"] == "rotation")
        cap = (f'<span class="rank">{n}.</span>{name(f)} · {_e(c["animation"])} · {_e(c["node"])} rotation: '
               f'max {_num(c["max_angle_deg"])}° at {_num(c["worst_time"])} s, mean {_num(c["mean_angle_deg"])}°, '
               f'{c["keys_in"]} → {c["keys_out"]} keys')
        entries.append((anchors[k[:3]], cap, figures.get(k[:3], unavailable())))
    chan_rows = []
    for n, (f, c) in enumerate(ranking, 1):
        a = anchors.get((f, c["animation_index"], c["node_index"])) if c["path"] == "rotation" else None
        chan_rows.append([str(n), name(f), _e(c["animation"]), _e(c["node"]), _e(c["path"]),
                          f'{c["keys_in"]} → {c["keys_out"]}', _num(c["max_angle_deg"]), _num(c["mean_angle_deg"]),
                          _num(c["rms_angle_deg"]), _num(c["worst_time"]), _num(c.get("max_distance")),
                          _num(c.get("max_value_error")), *_weight_cells(c), _plot_link(a)])
    chans_html = table([Column("#", True), "file", "animation", "node", "path", Column("keys", True),
                        Column("max °", True), Column("mean °", True), Column("rms °", True), Column("worst s", True),
                        Column("max distance", True), Column("max value error", True), *_weight_headers(), ""],
                       chan_rows,
                       css="channels", more="--format json lists every channel")
    return page("tweenkit check", "resampled in memory and measured against the source curves; "
                "angles in degrees, times in seconds, morph-target weights absolute", items,
                [(f"Worst {len(entries)} rotation channel(s)", _plot_section(entries)), ("Files", files_html),
                 ("All channels, worst first", chans_html), ("Findings", findings_html)])


# compare -----------------------------------------------------------------------------------


def compare_page(report: dict, figures: dict | None = None, *, plot_top: int = DEFAULT_PLOT_TOP, stats=None) -> str:
    """The page of ``compare`` (a report's ``to_dict()``); ``figures``: ``{(animation_index, node_index): fragment}``."""
    figures = figures or {}
    chans = worst_first(report["channels"])
    rot = plot_channels_compare(report["channels"], plot_top)
    anchors = {(c["animation_index"], c["node_index"]): f"plot-{n}" for n, c in enumerate(rot, 1)}
    s = report["summary"]
    items = [("reference", _e(report["reference"])), ("candidate", _e(report["candidate"])),
             ("channels", str(s["channels"])), ("max angle error", _angle(s["max_angle_deg"])),
             ("max distance", _num(s["max_distance"])), ("max weight error", _worst_weight(s)),
             ("max skinned-vertex error", _num(s.get("max_vertex_error"))), ("run", _stats_text(stats))]
    worst = s.get("worst")
    files_html = table(["reference", "candidate", Column("channels", True), Column("max °", True), "worst",
                        Column("max distance", True), Column("max vertex error", True), Column("max weight", True)],
                       [[_e(report["reference"]), _e(report["candidate"]), str(s["channels"]),
                         _num(s["max_angle_deg"]),
                         _e(f"{worst['animation']} / {worst['node']} at {_num(worst['time'])} s") if worst else "–",
                         _num(s["max_distance"]), _num(s.get("max_vertex_error")),
                         _num(s.get("max_weight_error"))]], css="files")
    skins_html = table(["animation", "node", Column("skin", True), Column("vertices", True),
                        Column("max vertex error", True), Column("at s", True)],
                       [[_e(k["animation"]), _e(k["node"]), str(k["skin"]), str(k["vertices"]),
                         _num(k["max_vertex_error"]), _num(k["time"])] for k in report.get("skins", [])],
                       css="skins") if report.get("skins") else ""
    entries = []
    for n, c in enumerate(rot, 1):
        k = (c["animation_index"], c["node_index"])
        cap = (f'<span class="rank">{n}.</span>{_e(c["animation"])} · {_e(c["node"])} rotation: '
               f'max {_num(c["max_angle_deg"])}° at {_num(c["worst_time"])} s, mean {_num(c["mean_angle_deg"])}°, '
               f'{c["keys_in"]} → {c["keys_out"]} keys')
        entries.append((anchors[k], cap, figures.get(k, unavailable())))
    rows = [[str(n), _e(c["animation"]), _e(c["node"]), _e(c["path"]), f'{c["keys_in"]} → {c["keys_out"]}',
             _num(c["max_angle_deg"]), _num(c["mean_angle_deg"]), _num(c["rms_angle_deg"]), _num(c["worst_time"]),
             _num(c["max_distance"]), _num(c["shell_distance"], 3), _num(c.get("max_value_error")),
             *_weight_cells(c), _plot_link(anchors.get((c["animation_index"], c["node_index"])) if c["path"] == "rotation" else None)]
            for n, c in enumerate(chans, 1)]
    chans_html = table([Column("#", True), "animation", "node", "path", Column("keys", True), Column("max °", True),
                        Column("mean °", True), Column("rms °", True), Column("worst s", True),
                        Column("max distance", True), Column("shell", True), Column("max value error", True),
                        *_weight_headers(), ""],
                       rows, css="channels", more="--format json lists every channel")
    return page("tweenkit compare", "the candidate's curves as a player evaluates them, against the reference's; "
                "angles in degrees, times in seconds, morph-target weights absolute", items,
                [(f"Worst {len(entries)} rotation channel(s)", _plot_section(entries)), ("Files", files_html),
                 ("All channels, worst first", chans_html), ("Skinned meshes", skins_html),
                 ("Channels without a counterpart (not measured)", _unmatched_table(report.get("unmatched") or []))])


def _unmatched_table(rows: list[dict]) -> str:
    """The channels :func:`tweenkit.measurement.matching.unmatched_channels` found, or a line saying
    every channel met its counterpart."""
    if not rows:
        return "<p>none: every channel met its counterpart</p>"
    return table(["side", "animation", "node", "path", "where", "why", "ignored"],
                 [[r["side"], r["animation"], r["node"], r["path"], r["where"], r["reason"],
                   "yes" if r.get("ignored") else ""] for r in rows], css="channels")


# gimbal ------------------------------------------------------------------------------------


def gimbal_page(results, threshold: float, figures: dict | None = None, *, plot_top: int = DEFAULT_PLOT_TOP,
                stats=None, wording=None) -> str:
    """The page of a ``gimbal`` batch. ``results``: ``(path, findings or None, error or None)`` as the
    command collects them; ``figures``: ``{(file, animation_index, where, order): fragment}``;
    ``wording`` as :func:`check_page`'s."""
    figures = figures or {}
    say = _worded(wording)
    ranking = gimbal_ranking(results)
    keys = plot_keys_gimbal(ranking, plot_top)
    anchors = {k: f"plot-{n}" for n, k in enumerate(keys, 1)}
    flagged = sum(f.flagged for _, f in ranking)
    orders = sorted({f.order for _, f in ranking})
    readable = sum(1 for _, fs, e in results if e is None)
    root, name = _namer([p for p, _, _ in results])
    items = [("files", f"{readable} readable, {len(results) - readable} unreadable")] + (
        [("folder", _e(root))] if root else []) + [
             ("channels × orders", f"{len(ranking)}: {flagged} flagged (margin < {threshold:g}°)"),
             ("orders", _e(", ".join(orders)) or "–"), ("run", _stats_text(stats))]
    file_rows = []
    for path, fs, err in results:
        if err is not None:
            file_rows.append([name(path), _badge("error"), "0", "0", "–", "–", _e(" ".join(str(say(err)).split()))])
            continue
        w = min(fs, key=lambda f: f.min_margin_deg, default=None)
        n_flag = sum(f.flagged for f in fs)
        file_rows.append([name(path), _badge("flagged" if n_flag else "ok"), str(len(fs)), str(n_flag),
                          _deg(w.min_margin_deg) if w else "–",
                          _e(f"{w.animation} / {w.node} {w.order} at {_num(w.worst_time)} s") if w else "–", ""])
    files_html = table(["file", "status", Column("channels × orders", True), Column("flagged", True),
                        Column("min margin °", True), "worst", "error"], file_rows, css="files")
    entries = []
    for n, k in enumerate(keys, 1):
        path, f = ranking[n - 1]
        cap = (f'<span class="rank">{n}.</span>{name(path)} · {_e(f.animation)} · {_e(f.node)} · {_e(f.order)}: '
               f'min margin {_deg(f.min_margin_deg)}° at {_num(f.worst_time)} s'
               + (f' {_badge("flagged")}' if f.flagged else "")
               + f'; best order {_e(f.recommended_order)} (margin {_deg(f.recommended_margin_deg)}°)'
               + (f'; --method euler strays {_deg(f.euler_vs_slerp_deg)}°' if f.euler_method_applies else
                  f"; {_e(f.interpolation)} sampler: --method euler does not apply"))
        entries.append((anchors[k], cap, figures.get(k, unavailable())))
    rows = []
    for n, (path, f) in enumerate(ranking, 1):
        k = (path, f.animation_index, f.where, f.order)
        below = ", ".join(f"{_num(a)}–{_num(b)} s" for a, b in f.intervals[:4]) + (
            f", … (+{len(f.intervals) - 4})" if len(f.intervals) > 4 else "")
        rows.append([str(n), name(path), _e(f.animation), _e(f.node), _e(f.order), _deg(f.min_margin_deg),
                     _num(f.worst_time), _badge("flagged") if f.flagged else "", _e(below), str(len(f.euler_flips)),
                     _deg(f.euler_vs_slerp_deg) if f.euler_method_applies else "n/a",
                     _e(f"{f.recommended_order} ({_deg(f.recommended_margin_deg)}°)"), _plot_link(anchors.get(k))])
    chans_html = table([Column("#", True), "file", "animation", "node", "order", Column("min margin °", True),
                        Column("at s", True), "flagged", f"below {threshold:g}°", Column("flips", True),
                        Column("euler vs slerp °", True), "best order", ""], rows, css="channels",
                       more="--format json lists every channel")
    return page("tweenkit gimbal", "distance of each rotation channel from gimbal lock once written as Euler "
                "angles (XYZ: X first, fixed axes); degrees and seconds", items,
                [(f"Nearest {len(entries)} channel(s) to lock", _plot_section(entries)), ("Files", files_html),
                 ("All channels, nearest to lock first", chans_html)])
