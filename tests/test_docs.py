"""The READMEs: README.md fits on a screen and starts with the two commands that
exist, the first installing what the Quick start uses; lib/README.md's rules
catalogue is what `tweenkit rules --format json` gives now; every shown `$ tweenkit`
session is the tool's output; links resolve; the command lines they show use real
options; the library example runs.

Regenerate the catalogue with ``python tests/docs/rules_catalogue.py`` and the
sessions with ``python tests/docs/sessions.py``.
"""
from __future__ import annotations

import re
import shutil
import sys
import unicodedata
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "docs"))

import rules_catalogue  # noqa: E402
import sessions  # noqa: E402

README = ROOT / "README.md"
READMES = [README, ROOT / "cli" / "README.md", ROOT / "lib" / "README.md", ROOT / "tests" / "bench" / "README.md"]
#: README.md's size limit (issue #15: a README that fits on a screen).
README_MAX_BYTES = 10_240
#: The install command, the first ```sh block of README.md.
INSTALL_COMMAND = ("python3 -m venv .venv && . .venv/bin/activate && pip install '.[plots]' && "
                   "tweenkit resample samples/tank.gltf -o tank_30fps.glb --fps 30")
#: Options that need a pip extra: the Quick start may show them only when the install command installs it.
EXTRA_OPTIONS = {"--html": "plots", "--plot": "plots", "--dask-scheduler": "dask"}

_FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.M | re.S)


def _blocks(text: str, lang: str | None = None) -> list[str]:
    """The fenced code blocks of ``text`` (their bodies), optionally only those of ``lang``."""
    return [m.group(2) for m in _FENCE.finditer(text) if lang is None or m.group(1).strip() == lang]


def _ci_command() -> str:
    """The command `.ci/run` runs: its last line that is not blank or a comment."""
    lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    return [ln for ln in lines if ln and not ln.startswith("#")][-1]


def test_rules_catalogue_is_current():
    text = rules_catalogue.README.read_text(encoding="utf-8")
    made = rules_catalogue.block(rules_catalogue.rules_json())
    assert rules_catalogue.current(text) == made, (
        f"lib/README.md's rules catalogue differs from `tweenkit rules --format json`; "
        f"update it with `{rules_catalogue.UPDATE_HINT}`")


def test_rules_catalogue_update_rewrites_only_the_marked_block(tmp_path):
    page = tmp_path / "README.md"
    block = rules_catalogue.block({"rules": []})
    page.write_text(f"intro\n\n{rules_catalogue.BEGIN}\nstale\n{rules_catalogue.END}\n\nafter | x\n")
    data = {"rules": [{"code": "X_Y", "severity": "warning", "effective": "off", "scope": "scene",
                       "validator": False, "description": "a | b,\n  wrapped"}]}
    assert rules_catalogue.update(page, data) is True
    text = page.read_text()
    assert text.startswith("intro\n\n") and text.endswith("\n\nafter | x\n")
    assert "| `X_Y` | warning | scene |  | a \\| b, wrapped |" in text and "off" not in text
    assert rules_catalogue.update(page, data) is False
    assert block.startswith(rules_catalogue.BEGIN) and block.endswith(rules_catalogue.END)


def test_readme_fits_on_a_screen():
    size = len(README.read_bytes())
    assert size <= README_MAX_BYTES, (f"README.md is {size:,} bytes (limit {README_MAX_BYTES:,}); "
                                      "move reference text to cli/README.md or lib/README.md")


def test_readme_starts_with_the_install_and_the_ci_test_command():
    sh = [b.strip("\n") for b in _blocks(README.read_text(encoding="utf-8"), "sh")]
    assert len(sh) >= 2
    assert sh[0] == INSTALL_COMMAND
    assert sh[1] == _ci_command(), "README.md's test command must be exactly what .ci/run runs"


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*]", "", heading).strip().lower()
    keep = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LN")
    return keep.replace(" ", "-")


def _anchors(text: str) -> set[str]:
    body = _FENCE.sub("", text)
    seen: dict[str, int] = {}
    out = set(re.findall(r'<a id="([^"]+)"', body))
    for m in re.finditer(r"^#{1,6} +(.+?) *#*$", body, re.M):
        s = _slug(m.group(1))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


@pytest.mark.parametrize("page", READMES, ids=lambda p: str(p.relative_to(ROOT)))
def test_readme_links_resolve(page):
    text = page.read_text(encoding="utf-8")
    bad = []
    for target in re.findall(r"\]\(([^)\s]+)\)", _FENCE.sub("", text)):
        if re.match(r"[a-z]+:", target):
            continue                       # https:, mailto:
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest.read_text(encoding="utf-8")):
            bad.append(f"{target}: no heading with that anchor in {dest.relative_to(ROOT)}")
    assert not bad, f"{page.relative_to(ROOT)}: " + "; ".join(bad)


def _options() -> dict[str, set[str]]:
    import typer.main

    from tweenkit_cli.app import app

    group = typer.main.get_command(app)
    top = {o for p in group.params for o in p.opts + p.secondary_opts} | {"--help", "-h"}
    return {name: top | {o for p in cmd.params for o in p.opts + p.secondary_opts}
            for name, cmd in group.commands.items()}


@pytest.mark.parametrize("page", READMES, ids=lambda p: str(p.relative_to(ROOT)))
def test_command_lines_use_real_options(page):
    """Every `tweenkit COMMAND ...` line in a code block names options COMMAND has."""
    options = _options()
    bad = []
    for body in _blocks(page.read_text(encoding="utf-8")):
        lines = body.splitlines()
        for i, line in enumerate(lines):
            m = re.match(r"(?:\$ )?tweenkit +([a-z]+)\b(.*)", line)
            step = re.match(r" *(?:- )?(?:run|script): +tweenkit +([a-z]+)\b(.*)", line)   # a CI step (YAML)
            if not (m or step):
                continue
            command, rest = (m or step).groups()
            for more in lines[i + 1:] if m else ():     # usage continued on indented lines
                if not more.startswith(" ") or more.lstrip().startswith(("$", "#", "→")):
                    break
                rest += " " + more
            rest = rest.split(" # ")[0]
            if command not in options:
                bad.append(f"{command}: no such command")
                continue
            for opt in re.findall(r"(?<![\w-])(--?[a-z][a-z-]*)", rest):
                if opt not in options[command]:
                    bad.append(f"tweenkit {command} {opt}")
    assert not bad, f"{page.relative_to(ROOT)} shows options that `--help` does not have: {sorted(set(bad))}"


def test_readme_ci_snippets_are_yaml_and_name_the_hook():
    """README.md's "In CI" YAML parses, and its pre-commit snippet names the hook .pre-commit-hooks.yaml has."""
    blocks = [yaml.safe_load(b) for b in _blocks(README.read_text(encoding="utf-8"), "yaml")]
    assert len(blocks) == 3
    hooks = {h["id"] for h in yaml.safe_load((ROOT / ".pre-commit-hooks.yaml").read_text())}
    config = next(b for b in blocks if isinstance(b, dict) and "repos" in b)
    assert {h["id"] for r in config["repos"] for h in r["hooks"]} <= hooks
    steps = next(b for b in blocks if isinstance(b, dict) and "steps" in b)["steps"]
    assert any("upload-sarif" in s.get("uses", "") for s in steps)
    assert any("--format github" in s.get("run", "") for s in steps)


def test_readme_library_example_runs(tmp_path, monkeypatch):
    (python,) = _blocks(README.read_text(encoding="utf-8"), "python")
    assert len(python.strip().splitlines()) == 5
    (tmp_path / "samples").mkdir()
    for name in ("tank.gltf", "tank.bin"):
        shutil.copy(ROOT / "samples" / name, tmp_path / "samples" / name)
    monkeypatch.chdir(tmp_path)
    exec(compile(python, "README.md", "exec"), {"__name__": "readme_example"})
    assert (tmp_path / "tank_30.glb").is_file()


def test_quick_start_needs_nothing_the_install_command_leaves_out():
    """The first command installs every extra the Quick start's lines use (it once installed
    none, and `gimbal … --html` failed)."""
    text = README.read_text(encoding="utf-8")
    install = _blocks(text, "sh")[0]
    extras = set(re.findall(r"pip install '\.\[([a-z,]+)\]'", install)[0].split(",")) if "[" in install else set()
    quick = _blocks(text.split("## Quick start", 1)[1], "sh")[0]
    used = {EXTRA_OPTIONS[o] for o in re.findall(r"(?<![\w-])--[a-z-]+", quick) if o in EXTRA_OPTIONS}
    assert used and used <= extras, f"the Quick start needs {sorted(used)}; the install command installs {sorted(extras)}"


@pytest.mark.parametrize("page", READMES, ids=lambda p: str(p.relative_to(ROOT)))
def test_sessions_are_what_the_tool_prints(page):
    """Every shown `$ tweenkit …` session is the tool's own output, character for character (the
    gimbal example once showed `‹` where the tool prints `<`; the reduce report 22 keys where the
    tool keeps 30). Only sessions.ILLUSTRATIONS, over inputs nobody has, are not run."""
    stale = sessions.stale(page)
    assert not stale, (f"{page.relative_to(ROOT)}: {len(stale)} session(s) differ from a real run, the first "
                       f"starting {stale[0][0].splitlines()[0]!r}; regenerate with `{sessions.UPDATE_HINT}`")


def test_the_shown_sessions_are_run():
    """The checked sessions include the gimbal, inspect, reduce --report, compare --format json and
    refused-file examples, and an edited output is caught."""
    bodies = [b for page in READMES for _, _, b in sessions.sessions(page.read_text(encoding="utf-8"))]
    firsts = " | ".join(b.splitlines()[0] for b in bodies)
    for command in ("tweenkit gimbal samples/", "tweenkit inspect samples/tank.gltf", "tweenkit inspect bad.gltf",
                    "--report tank_reduced.json", "tweenkit resample negative.gltf"):
        assert command in firsts, command
    assert any("tweenkit compare samples/tank.gltf tank_5.glb --format json" in b for b in bodies)
    body = next(b for b in bodies if b.startswith("$ tweenkit inspect bad.gltf"))
    assert sessions.session_output(body) == body
    assert sessions.session_output(body.replace("17 accessors", "18 accessors")) == body
