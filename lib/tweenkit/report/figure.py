"""The one plot of a rotation channel, drawn with matplotlib from :class:`~tweenkit.report.curves.Curves`.

Three axes sharing time: the source and the candidate rotation as Euler
angles with their keys marked, the angle between them, the margin to gimbal
lock; the lock zone is shaded in all three (the middle angle within
``lock_margin`` of ±90° as a band, and the times when the source is that
close to lock as columns). Degrees and seconds. The curves come computed
(:mod:`tweenkit.measurement.plot_curves`); this module only draws them, as
PNG or SVG bytes (:func:`figure_bytes`, ``gimbal --plot``) or as an HTML
fragment for a page (:func:`figure`, :func:`unavailable` when there is none).

matplotlib (Agg, through ``Figure`` and ``FigureCanvasAgg``: no pyplot, no
global state) is imported only to draw: it is the extra "plots". Given the
same curves and backend, the bytes are the same from run to run.
"""
from __future__ import annotations

import base64
import io

import numpy as np

from tweenkit.extras import missing
from tweenkit.report.curves import Curves
from tweenkit.report.escape import html as _e

#: Figure size (inches) and resolution of a PNG plot.
FIGURE_SIZE = (9.6, 6.4)
FIGURE_DPI = 80

#: The error and margin axes reach this many times the curve's maximum; their labels sit in the
#: free band above it, so no label covers a curve.
ERROR_HEADROOM = 1.25

#: Keys are marked when a curve has at most this many (else the marks would hide the curve).
MAX_MARKED_KEYS = 600

IMAGE_FORMATS = ("png", "svg")


def unavailable(detail=None) -> str:
    """The fragment a page shows instead of a plot: ``plot unavailable`` and, when given, why
    (escaped here: it may hold names from a file)."""
    return f'<p class="plot-error">plot unavailable{": " + _e(detail) if detail is not None else ""}</p>'


def figure(curves: Curves, fmt: str = "png", *, alt: str = "") -> str:
    """One plot as an HTML fragment: ``<img class="plot-img" src="data:image/png;base64,…">`` or inline ``<svg>``."""
    data = figure_bytes(curves, fmt)
    if fmt == "png":
        w, h = (int(round(x * FIGURE_DPI)) for x in FIGURE_SIZE)
        return (f'<img class="plot-img" width="{w}" height="{h}" alt="{_e(alt)}" '
                f'src="data:image/png;base64,{base64.b64encode(data).decode("ascii")}">')
    text = data.decode("utf-8")
    svg = text[text.index("<svg"):]
    return svg.replace("<svg ", f'<svg class="plot-img" role="img" aria-label="{_e(alt)}" ', 1)


#: matplotlib settings for every figure: reproducible SVG, simplified paths.
_RC = {"svg.hashsalt": "tweenkit", "svg.fonttype": "path", "path.simplify": True}


def _matplotlib():
    """matplotlib (imported here, lazily: it is the extra "plots" and costs ~0.5 s)."""
    try:
        import matplotlib
    except ImportError:
        raise missing("plots", "`html`") from None
    return matplotlib


def figure_bytes(curves: Curves, fmt: str = "png") -> bytes:
    """The one plot of Euler curves, error and lock margin (the lock zone shaded), as PNG or SVG
    bytes: the ``--html`` pages embed it, ``gimbal --plot`` writes it as a file."""
    if fmt not in IMAGE_FORMATS:
        raise ValueError(f"Expected fmt among {IMAGE_FORMATS}, got {fmt!r}.")
    with _matplotlib().rc_context(_RC):
        fig = draw_figure(curves)
        buf = io.BytesIO()
        if fmt == "png":
            fig.savefig(buf, format="png", metadata={"Software": None})
        else:
            fig.savefig(buf, format="svg", metadata={"Date": None})
    return buf.getvalue()


def draw_figure(curves: Curves):
    """The matplotlib ``Figure`` (on an Agg canvas, no pyplot) that :func:`figure_bytes` saves.

    Three axes sharing time (s): Euler angles (°) with the legend *above* the axes, the error (°)
    and the margin to lock (°). Each text label sits in a band above its curve's maximum
    (:data:`ERROR_HEADROOM`), so no legend or label covers a curve."""
    matplotlib = _matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazily, with matplotlib
    from matplotlib.figure import Figure

    c = curves
    with matplotlib.rc_context(_RC):
        fig = Figure(figsize=FIGURE_SIZE, dpi=FIGURE_DPI)
        FigureCanvasAgg(fig)
        ax_e, ax_err, ax_m = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1.35, 1]})
        t = c.times
        thr = c.lock_margin
        locked = c.margin < thr
        for ax in (ax_e, ax_err, ax_m):
            if np.any(locked):
                ax.fill_between(t, 0, 1, where=locked, transform=ax.get_xaxis_transform(), color="tab:red",
                                alpha=0.10, lw=0, step="mid")
        curves_deg = [c.source] + ([c.candidate] if c.candidate is not None else [])
        lo = min(float(x.min()) for x in curves_deg)
        hi = max(float(x.max()) for x in curves_deg)
        # The bands are about the middle angle: only over the range it spans (at least ±90°).

        bands, (b_lo, b_hi) = c.bands, c.band_range
        for i, (z0, z1) in enumerate(bands):
            ax_e.axhspan(z0, z1, color="tab:red", alpha=0.12, lw=0,
                         label=f"lock zone (middle angle within {thr:g}° of ±90°)" if i == 0 else None)
        names = ("first", "middle", "last")
        for n, axis in enumerate(c.order):
            colour = f"C{n}"
            ax_e.plot(t, c.source[:, n], color=colour, lw=1.5, label=f"{axis} ({names[n]}) {c.source_label}")
            if 0 < len(c.source_keys) <= MAX_MARKED_KEYS:
                ax_e.plot(t[c.source_keys], c.source[c.source_keys, n], "o", color=colour, ms=4, mfc="white",
                          mew=1.2, label="source keys" if n == 0 else None)
            if c.candidate is not None:
                ax_e.plot(t, c.candidate[:, n], color=colour, lw=1.0, ls="--", label=f"{axis} {c.candidate_label}")
                if 0 < len(c.candidate_keys) <= MAX_MARKED_KEYS:
                    ax_e.plot(t[c.candidate_keys], c.candidate[c.candidate_keys, n], "x", color=colour, ms=3.5,
                              mew=1.0, label=f"{c.candidate_label} keys" if n == 0 else None)
        ax_e.set_ylim(min(lo, b_lo) - 15, max(hi, b_hi) + 15)
        ax_e.set_ylabel(f"{c.order} Euler angle (°)")
        ax_e.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=7, frameon=False,
                    borderaxespad=0.2)
        if c.error is not None and len(c.error):
            i = int(np.argmax(c.error))
            ax_err.plot(t, c.error, color="tab:purple", lw=1.2)
            ax_err.fill_between(t, 0, c.error, color="tab:purple", alpha=0.15, lw=0)
            ax_err.plot([t[i]], [c.error[i]], "o", color="tab:red", ms=4)
            ax_err.set_ylim(0, max(float(c.error[i]) * ERROR_HEADROOM, 1e-6))
            error_label = f"{c.error_label}: max {c.error[i]:.4g}° at {t[i]:.4g} s (red dot)"
        else:
            error_label = c.error_label
            ax_err.text(0.5, 0.5, "no candidate curve", transform=ax_err.transAxes, ha="center", va="center",
                        fontsize=8, color="0.4")
        ax_err.set_ylabel("error (°)", fontsize=8)
        # The labels sit in the band above each curve's maximum (ERROR_HEADROOM), so none covers a curve.
        ax_err.text(0.005, 0.97, error_label, transform=ax_err.transAxes, ha="left", va="top", fontsize=7,
                    color="0.3")
        ax_m.plot(t, c.margin, color="k", lw=1.1)
        ax_m.axhspan(0, thr, color="tab:red", alpha=0.12, lw=0)
        ax_m.axhline(thr, color="tab:red", ls="--", lw=0.8)
        ax_m.set_ylim(0, 90 * ERROR_HEADROOM)   # the margin is at most 90°: its label above that
        ax_m.set_yticks([0, 30, 60, 90])
        ax_m.set_ylabel("margin (°)", fontsize=8)
        ax_m.text(0.005, 0.97, f"margin to lock (source); below {thr:g}° shaded", transform=ax_m.transAxes,
                  ha="left", va="top", fontsize=7, color="0.3")
        ax_m.set_xlabel("time (s)")
        for ax in (ax_e, ax_err, ax_m):
            ax.tick_params(labelsize=7)
            ax.grid(True, lw=0.3, alpha=0.5)
        # A fixed layout: tight_layout would cost a whole extra draw per figure.
        fig.subplots_adjust(left=0.085, right=0.985, top=0.855, bottom=0.075, hspace=0.13)
    return fig

