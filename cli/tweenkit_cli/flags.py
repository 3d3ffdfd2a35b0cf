"""The one place where the library's option names become the CLI's flags.

The library names an option by its field, in backticks (``ResampleOptions``:
"`fps` must be a positive number, got 0"; a hint: "use a lower `fps`"). Every
message the CLI shows goes through :func:`as_flags`, so the user reads
"--fps must be a positive number, got 0". A backticked name that is no option
(a command, a code) is left as it is.
"""
from __future__ import annotations

import re

#: Library field -> CLI flag: the fields of the options classes (``ResampleOptions``,
#: ``ReduceOptions``, ``CheckOptions``, ``CompareOptions``, ``GimbalOptions``) and the
#: fields of the request (:class:`tweenkit.pipelines.request.Request`, ``Loading``). A flag keeps the CLI's units, which are the fields' own
#: (``max_angle_deg`` is ``--max-angle``, degrees).
FLAGS = {
    "fps": "--fps", "method": "--method", "euler_order": "--euler-order", "animations": "--animation",
    "max_angle_deg": "--max-angle", "max_distance": "--max-distance", "max_translation": "--max-translation",
    "max_scale": "--max-scale", "max_weight": "--max-weight", "shell_distance": "--shell-distance",
    "keep_constant": "--keep-constant", "strict": "--strict",
    "max_samples": "--max-samples", "force": "--force", "uri_root": "--uri-root", "overwrite_inputs": "--in-place",
    "in_place": "--in-place", "output": "-o",
    "suffix": "--suffix", "jobs": "--jobs", "scheduler": "--dask-scheduler", "severity": "--severity",
    "only": "--only", "ignore": "--ignore", "orders": "--order", "margin_deg": "--margin",
    "write_orient": "--write-orient", "flatten": "--flatten", "plot_top": "--plot-top", "plot_dir": "--plot", "html": "--html",
    "report": "--report",
}

_NAME = re.compile(r"`([a-z_]+)`")


def given(options_class, **flags):
    """``options_class`` with the flags that were given (None: not given, the library's default
    stands), so a default is written once, in the library's defaults constant."""
    return options_class(**{k: v for k, v in flags.items() if v is not None})


def flagged_rules(rules: list[dict]) -> list[dict]:
    """:func:`tweenkit.rules.describe_rules` rows with their descriptions in flags."""
    return [dict(r, description=as_flags(r["description"])) for r in rules]


def as_flags(text) -> str:
    """``text`` with every backticked option name replaced by its flag."""
    if text is None:
        return text
    return _NAME.sub(lambda m: FLAGS.get(m.group(1), m.group(0)), str(text))
