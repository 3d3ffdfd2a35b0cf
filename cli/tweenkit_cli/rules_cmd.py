"""``tweenkit rules``: list every animation data rule ``check`` applies.

A plain function with Typer-annotated parameters; ``app.py`` registers it
with ``app.command("rules")(rules)``. Each rule is listed with its code, its
default severity, the severity ``[tool.tweenkit]`` gives it here (``off``
when ignored), what it reads (``document``: the raw glTF JSON and accessors,
so it works on files the reader refuses; ``scene``: a loaded scene, glTF or
USD; ``threshold`` / ``check``: emitted by ``check`` itself) and a one-line
description. ``--format json`` is stable::

    {"rules": [{"code": "ACCESSOR_ANIMATION_INPUT_NEGATIVE", "severity": "error", "effective": "error",
                "scope": "document", "validator": true,
                "description": "animation key times must not be negative"}, ...]}
"""
from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from . import exits
from .options import quiet_option


class RulesFormat(str, Enum):
    text = "text"
    json = "json"


def rules(
    format: RulesFormat = typer.Option(RulesFormat.text, "--format", case_sensitive=False, help="Listing format."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the listing here instead of stdout."),
    quiet: bool = quiet_option(),
) -> int:
    """List every rule: code, severity, what it reads and what it checks."""
    import json

    from tweenkit.pipelines.check import options_from
    from tweenkit.pipelines.config import load_defaults

    from .flags import flagged_rules
    from .render import emit

    data = flagged_rules(options_from(load_defaults(), {}).described_rules())
    if format is RulesFormat.json:
        emit(json.dumps({"rules": data}, indent=2), output)
        return exits.OK
    lines = []
    for r in data:
        sev = r["effective"] if r["effective"] == r["severity"] else f"{r['effective']} (default {r['severity']})"
        origin = "validator code" if r["validator"] else "tweenkit"
        lines += [f"{r['code']}  [{sev}; {r['scope']}; {origin}]", f"    {r['description']}"]
    validator = sum(r["validator"] for r in data)
    lines += ["", f"{len(data)} rules, {validator} with the Khronos glTF-Validator's codes. document rules read the "
              "raw glTF JSON and accessors (they work on files the reader refuses); scene rules read the loaded "
              "scene (glTF or USD). Configure with --ignore, --only, --severity CODE=LEVEL or [tool.tweenkit]."]
    emit("\n".join(lines), output)
    return exits.OK
