"""Files whose names, and whose nodes' and animations' names, are hostile to every report medium
(shared by ``names_cases.py`` and ``tests/cli/test_cli_names.py``)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from gltf_builder import Builder, quats_about_y

#: Rich markup, HTML, a Markdown table pipe, a spreadsheet formula, terminal escapes (window
#: title, clear screen) and a GitHub workflow command, in one node or animation name.
HOSTILE = "a[/bold]<script>alert(1)</script>|=cmd\x1b]0;pwned\x07\x1b[2J%0A::warning::x"
#: The same for a file name (no ``/``; legal on Linux).
HOSTILE_FILE = "f[bold]<b>|=cmd\x1b]0;pwned\x07\x1b[2J:,x"
#: What a terminal acts on: C0 controls but tab and newline, DEL and C1.
RAW_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def hostile_gltf(path: Path, node: str = HOSTILE, animation: str = HOSTILE) -> Path:
    """One node and one LINEAR rotation (0 -> 89 -> 0 degrees about Y: near XYZ's lock, and a 30 fps
    resample misses the peak, so ``check --max-angle 0.0001`` and ``gimbal`` both flag it), named
    ``node`` and ``animation``; ``.glb`` or ``.gltf`` with its buffer as a data URI (so the
    file's own name never appears in a URI)."""
    b = Builder()
    b.node(name=node)
    t = b.accessor(np.linspace(0.0, 1.0, 5), minmax=True)
    q = b.accessor(quats_about_y(np.array([0.0, 30.0, 89.0, 30.0, 0.0])))
    b.animation([(0, "rotation", t, q, "LINEAR")], name=animation)
    return b.write(Path(path), mode="glb" if Path(path).suffix == ".glb" else "datauri")
