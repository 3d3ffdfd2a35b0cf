"""Hostile ``pyproject.toml`` files (a repository's, found from the working folder): every
command that reads ``[tool.tweenkit]`` (``check``, ``rules``) refuses a wrong shape, a bad
value, an unknown key, broken TOML and a file too large or too deeply nested, in one line
naming the file, the table and the key (or the line)."""
from __future__ import annotations

from helpers import ROOT
from hostile.cases import Case

TANK = ROOT / "samples" / "tank.gltf"

#: (name, pyproject.toml text, what the refusal says after "pyproject.toml: ")
PYPROJECTS = [
    ("tool-not-a-table", 'tool = "x"\n', "tool: must be a table, got 'x'"),
    ("tweenkit-not-a-table", "[tool]\ntweenkit = 5\n", "[tool] tweenkit: must be a table, got 5"),
    ("fps-nan", "[tool.tweenkit]\nfps = nan\n", "[tool.tweenkit] fps: must be a positive number, got nan"),
    ("fps-zero", "[tool.tweenkit]\nfps = 0\n", "[tool.tweenkit] fps: must be a positive number, got 0"),
    ("fps-negative", "[tool.tweenkit]\nfps = -30\n", "[tool.tweenkit] fps: must be a positive number, got -30"),
    ("fps-bool", "[tool.tweenkit]\nfps = true\n", "[tool.tweenkit] fps: must be a positive number, got true"),
    ("max-angle-nan", "[tool.tweenkit]\nmax-angle = nan\n",
     "[tool.tweenkit] max-angle: must be a non-negative number, got nan"),
    ("method-bogus", '[tool.tweenkit]\nmethod = "bogus"\n',
     "[tool.tweenkit] method: must be one of auto, slerp, lerp, euler, got 'bogus'"),
    ("strict-int", "[tool.tweenkit]\nstrict = 1\n", "[tool.tweenkit] strict: must be true or false, got 1"),
    ("fps-subtable", "[tool.tweenkit.fps]\na = 1\n", "[tool.tweenkit] fps: must be a positive number, got {'a': 1}"),
    ("severity-level", '[tool.tweenkit.severity]\nTWEENKIT_LONG_KEY_GAP = "loud"\n',
     "[tool.tweenkit.severity] TWEENKIT_LONG_KEY_GAP: must be one of error, warning, info, off, got 'loud'"),
    ("unknown-key", "[tool.tweenkit]\nfsp = 30\n", "[tool.tweenkit] fsp: unknown setting; did you mean fps?"),
    ("control-key", '[tool.tweenkit]\n"\\u001b[2J" = 1\n', "[tool.tweenkit] '\\x1b[2J': unknown setting"),
    ("key-twice", "[tool.tweenkit]\nmax-angle = 1\nmax_angle = 2\n",
     "[tool.tweenkit] max_angle: given twice (also as max-angle)"),
    ("not-toml", "[tool.tweenkit\nfps = 3\n", "line 1, column 15: not valid TOML: Expected ']'"),
    ("not-utf8", b"[tool.tweenkit]\nmethod = '\xff'\n", "line 2: not UTF-8 text"),
    ("deep-arrays", "a = " + "[" * 20_000 + "]" * 20_000 + "\n", "line 1: brackets nested more than 16 deep"),
    ("deep-dotted-key", ".".join(["a"] * 30_000) + " = 1\n", "line 1: a dotted key of more than 16 parts"),
    ("huge", "[tool.tweenkit]\n" + "# padding\n" * 100_000, "larger than 128 KiB"),
    ("long-value", '[tool.tweenkit]\nmethod = "' + "x" * 100_000 + '"\n', "[tool.tweenkit] method: must be one of"),
]


def _case(name: str, text, says: str, command: list) -> Case:
    def build(folder):
        data = text if isinstance(text, bytes) else text.encode("utf-8")
        (folder / "pyproject.toml").write_bytes(data)
        return command

    def check(folder, proc):  # the refusal comes before any work: nothing on stdout, the file untouched
        assert proc.stdout == b""
        assert (folder / "pyproject.toml").read_bytes() == (text if isinstance(text, bytes) else text.encode())
        assert len(proc.stderr) < 400, proc.stderr  # a megabyte value is not echoed back

    return Case(f"config-{name}-{command[0]}", build, 2, check=check, timeout=30,
                says=f"pyproject.toml: {says}")


CASES = [_case(name, text, says, command) for name, text, says in PYPROJECTS
         for command in (["check", str(TANK)], ["rules"])]
