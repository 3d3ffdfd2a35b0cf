"""The lazily imported parts: usd-core (a core dependency whose pxr is imported only for USD) and
the extras ``plots``, ``dask``, ``draco``, ``samples``: the core works without the extras, and
each job whose module is missing says what to install.

A missing module is simulated by setting it (and its submodules) to None in
``sys.modules``, which makes ``import`` raise ImportError and ``find_spec`` find nothing.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import tweenkit as tk
from tweenkit import extras
from tweenkit.errors import MissingDependencyError

ROOT = Path(__file__).resolve().parents[2]
TANK = ROOT / "samples" / "tank.gltf"


def hide(monkeypatch, module: str) -> None:
    """Make ``module`` (and every submodule already imported) unimportable for this test."""
    for name in [m for m in sys.modules if m == module or m.startswith(module + ".")] + [module]:
        monkeypatch.setitem(sys.modules, name, None)


def test_pyproject_declares_the_extras():
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = " ".join(project["dependencies"])
    extra = project["optional-dependencies"]
    for package in ("matplotlib", "trimesh", "distributed", "scipy", "DracoPy"):
        assert package not in core
    assert "usd-core>=24.0" in project["dependencies"]  # pip install tweenkit reads and writes USD
    assert extra["usd"] == ["usd-core>=24.0"] and extra["plots"] == ["matplotlib>=3.6"]
    assert extra["samples"] == ["trimesh>=4.0"] and extra["dask"] == ["distributed>=2023.1"]
    assert extra["draco"] == ["DracoPy>=2.2"]
    for name in ("usd", "plots", "dask", "samples", "draco"):  # .ci/run installs [test]: it must hold them all
        assert set(extra[name]) <= set(extra["test"]), name
    for e, (module, package) in extras.EXTRAS.items():
        assert any(r.startswith(package) for r in (project["dependencies"] if e in extras.CORE else extra[e])), e


@pytest.mark.parametrize("extra,module,hint", [
    ("usd", "pxr", "pip install usd-core"), ("plots", "matplotlib", "pip install 'tweenkit[plots]'"),
    ("dask", "distributed", "pip install 'tweenkit[dask]'"), ("draco", "DracoPy", "pip install 'tweenkit[draco]'")])
def test_require_names_what_to_install(monkeypatch, extra, module, hint):
    assert extras.available(extra)
    extras.require(extra, "this job")
    hide(monkeypatch, module)
    assert not extras.available(extra)
    with pytest.raises(MissingDependencyError) as err:
        extras.require(extra, "this job")
    assert str(err.value).startswith("this job needs ") and str(err.value).endswith(": " + hint)


def test_reading_usd_without_usd_core(monkeypatch, tmp_path):
    src = tmp_path / "a.usda"
    src.write_text("#usda 1.0\n")
    hide(monkeypatch, "pxr")
    with pytest.raises(MissingDependencyError,
                       match=r"^reading or writing USD needs usd-core \(the pxr module\), a tweenkit dependency "
                             r"not installed here: pip install usd-core"):
        tk.load(src)


def test_converting_to_usd_without_usd_core(monkeypatch, tmp_path):
    from tweenkit.pipelines.convert import convert

    hide(monkeypatch, "pxr")
    with pytest.raises(MissingDependencyError, match=r"pip install usd-core"):
        convert(TANK, tmp_path / "t.usda")
    assert list(tmp_path.iterdir()) == []


def test_html_figures_without_matplotlib(monkeypatch):
    from tweenkit.report import figure as html

    hide(monkeypatch, "matplotlib")
    with pytest.raises(MissingDependencyError, match=r"^`html` needs matplotlib: pip install 'tweenkit\[plots\]'$"):
        html.figure(None)


#: Modules no core job may import: the extras' modules, and scipy (a test dependency only).
OPTIONAL = ("pxr", "matplotlib", "trimesh", "distributed", "dask", "scipy", "DracoPy")


def test_the_core_needs_no_extra(tmp_path):
    """With every optional module unimportable, the glTF jobs all run: library and CLI."""
    code = f"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {OPTIONAL!r}:
            raise ImportError(f"{{name}} is blocked")
sys.meta_path.insert(0, Block())
for m in {OPTIONAL!r}:
    try:
        __import__(m)
    except ImportError:
        pass
    else:
        raise SystemExit(m + " is not blocked")
import tweenkit as tk
from tweenkit_cli.app import main
tank, out = sys.argv[1], sys.argv[2]
scene = tk.load(tank)
new, _ = tk.resample(scene, tk.ResampleOptions(fps=30))
tk.save(new, out + "/lib.glb")
tk.measure(scene, new)
back = tk.load(tk.as_gltf2(new))
codes = [main(a) for a in (["resample", tank, "-o", out + "/cli.glb", "--fps", "24"], ["inspect", tank],
                           ["check", tank], ["compare", tank, out + "/cli.glb"], ["gimbal", tank],
                           ["reduce", tank, "-o", out + "/red.glb"], ["rules"])]
print(codes)
"""
    proc = subprocess.run([sys.executable, "-c", code, str(TANK), str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    codes = eval(proc.stdout.strip().splitlines()[-1])
    assert all(c in (0, 1) for c in codes), (codes, proc.stderr)
