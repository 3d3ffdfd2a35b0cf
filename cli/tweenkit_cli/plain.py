"""The plain form of ``tweenkit resample``, parsed without Typer, so a pipeline's commonest call
starts with only what it uses (Typer and click cost about as much to import as numpy).

The plain form is ``tweenkit resample INPUT -o OUTPUT`` with any of ``--fps F``,
``--method M``, ``--force``, ``-q``/``--quiet``, in any order, ``--flag=value`` too, where
INPUT is an existing file. Anything else (another flag, ``--help``, a value Typer would
refuse, a folder or a pattern) returns None and the command goes through Typer as usual, so
every message about a bad command line is Typer's own. The parameters are those of
:func:`tweenkit_cli.resample_cmd.resample` by name, with its defaults (a test checks that
they equal what Typer gives for the same arguments); :func:`tweenkit_cli.resample_run.execute`
runs them.
"""
from __future__ import annotations

import os
from pathlib import Path

#: Every parameter of ``resample`` and its default (all None or False: a flag not given).
DEFAULTS = {
    "inputs": None, "output": None, "fps": None, "method": None, "euler_order": None, "animation": None,
    "in_place": False, "report": None, "shell_distance": None, "write_orient": False, "flatten": False,
    "reduce_keys": False, "max_angle": None, "suffix": None, "jobs": None, "quiet": False, "verbose": False,
    "dask_scheduler": None, "force": False, "uri_root": None, "max_samples": None,
}

#: Flags of the plain form that take a value -> parameter.
_VALUED = {"-o": "output", "--output": "output", "--fps": "fps", "--method": "method"}
#: Flags of the plain form that take none -> parameter.
_SWITCHES = {"--force": "force", "-q": "quiet", "--quiet": "quiet"}


def parse(args: list[str]) -> dict | None:
    """The parameters of ``resample`` for ``args`` (the command line after ``tweenkit``) when
    it is the plain form; otherwise None."""
    if len(args) < 2 or args[0] != "resample":
        return None
    params, inputs, rest = dict(DEFAULTS), [], list(args[1:])
    while rest:
        token = rest.pop(0)
        name, eq, value = token.partition("=") if token.startswith("--") else (token, "", "")
        if name in _VALUED:
            if not eq:
                if not rest or rest[0].startswith("-"):
                    return None
                value = rest.pop(0)
            key = _VALUED[name]
            if params[key] is not None or not value:
                return None  # given twice or empty: Typer's rules
            params[key] = value
        elif name in _SWITCHES and not eq:
            params[_SWITCHES[name]] = True
        elif token.startswith("-"):
            return None
        else:
            inputs.append(token)
    if len(inputs) != 1 or params["output"] is None or not os.path.isfile(inputs[0]):
        return None
    params["inputs"], params["output"] = [Path(inputs[0])], Path(params["output"])
    return _converted(params)


def _converted(params: dict) -> dict | None:
    """``--fps`` as click's FLOAT and ``--method`` as the Method choice (case-insensitive), or None."""
    from .options import Method

    if params["fps"] is not None:
        try:
            params["fps"] = float(params["fps"])
        except ValueError:
            return None
    if params["method"] is not None:
        chosen = [m for m in Method if m.value == params["method"].lower()]
        if not chosen:
            return None
        params["method"] = chosen[0]
    return params
