"""The CLI's messages when an optional part is missing: exit 2, one line naming the extra,
before any work (no output written). Calls main() directly; a missing module is
simulated by setting it to None in ``sys.modules``."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest
from helpers import run_cli

SAMPLES = Path(__file__).resolve().parents[2] / "samples"
TANK = SAMPLES / "tank.gltf"
DEMO = SAMPLES / "gimbal_demo.gltf"


def hide(monkeypatch, module: str) -> None:
    for name in [m for m in sys.modules if m == module or m.startswith(module + ".")] + [module]:
        monkeypatch.setitem(sys.modules, name, None)


@pytest.mark.parametrize("module,args,text", [
    ("matplotlib", ["gimbal", str(DEMO), "--plot", "{tmp}"], "--plot needs matplotlib: pip install 'tweenkit[plots]'"),
    ("matplotlib", ["gimbal", str(DEMO), "--html", "{tmp}/g.html"],
     "--html needs matplotlib: pip install 'tweenkit[plots]'"),
    ("matplotlib", ["check", str(TANK), "--html", "{tmp}/c.html"],
     "--html needs matplotlib: pip install 'tweenkit[plots]'"),
    ("matplotlib", ["compare", str(TANK), str(TANK), "--html", "{tmp}/c.html"],
     "--html needs matplotlib: pip install 'tweenkit[plots]'"),
    ("pxr", ["resample", "{tmp}/a.usda", "-o", "{tmp}/b.usda", "--fps", "30"],
     "reading or writing USD needs usd-core (the pxr module), a tweenkit dependency not installed here: "
     "pip install usd-core"),
    ("pxr", ["convert", str(TANK), "{tmp}/t.usda"],
     "reading or writing USD needs usd-core (the pxr module), a tweenkit dependency not installed here: "
     "pip install usd-core"),
])
def test_a_missing_extra_is_named(monkeypatch, capsys, tmp_path, module, args, text):
    (tmp_path / "a.usda").write_text("#usda 1.0\n")
    hide(monkeypatch, module)
    code, out, err = run_cli(capsys, *[a.format(tmp=tmp_path) for a in args])
    assert code == 2, err
    assert text in err and err.count("\n") == 1 and "Traceback" not in err
    assert out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.usda"]  # nothing written
