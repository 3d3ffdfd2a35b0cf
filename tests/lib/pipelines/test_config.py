"""[tool.tweenkit]: shapes, values, unknown keys, TOML errors and bounds, each refused at its place."""
from __future__ import annotations

import pytest

from tweenkit.errors import InputError
from tweenkit.pipelines.check import FIELD_CHECKS, CheckOptions, options_from
from tweenkit.pipelines.config import load_defaults, settings
from tweenkit.pipelines.toml_file import MAX_BYTES, MAX_DEPTH, read_toml


def refusal(tmp_path, text) -> str:
    (tmp_path / "pyproject.toml").write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(InputError) as info:
        load_defaults(tmp_path)
    return str(info.value)


def test_every_check_option_has_one_check():
    """Every knob of CheckOptions (its resample's included) is a setting, checked by its field's own
    check: one rule whether it comes from the library, a flag or the file."""
    from dataclasses import fields

    from tweenkit.operations.resample import ResampleOptions
    from tweenkit.pipelines.check import SETTINGS

    knobs = {f.name for f in fields(CheckOptions) if f.name != "resample"}
    knobs |= {f"resample.{f.name}" for f in fields(ResampleOptions) if f.name != "animations"}
    assert set(SETTINGS.values()) == knobs and set(FIELD_CHECKS) == set(SETTINGS)
    assert FIELD_CHECKS["max_angle"] is CheckOptions.CHECKS["max_angle_deg"]
    assert FIELD_CHECKS["fps"] is ResampleOptions.CHECKS["fps"]


def test_values_come_back_as_used(tmp_path):
    (tmp_path / "pyproject.toml").write_text(
        '[tool.tweenkit]\nfps = 24\nmax-angle = 1\neuler_order = "zyx"\nstrict = true\n')
    assert load_defaults(tmp_path) == {"fps": 24.0, "max_angle": 1.0, "euler_order": "ZYX", "strict": True}
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "x"\n')
    assert load_defaults(tmp_path) == {}


@pytest.mark.parametrize("text, where", [
    ('tool = "x"', "tool: must be a table, got 'x'"),
    ("[tool]\ntweenkit = 5", "[tool] tweenkit: must be a table, got 5"),
    ("tool = [1]", "tool: must be a table, got [1]"),
    ("[tool.tweenkit]\nfps = nan", "[tool.tweenkit] fps: must be a positive number, got nan"),
    ("[tool.tweenkit]\nfps = 0", "[tool.tweenkit] fps: must be a positive number, got 0"),
    ("[tool.tweenkit]\nfps = -30", "[tool.tweenkit] fps: must be a positive number, got -30"),
    ('[tool.tweenkit]\nfps = "30"', "[tool.tweenkit] fps: must be a positive number, got '30'"),
    ("[tool.tweenkit]\nmax-angle = nan", "[tool.tweenkit] max-angle: must be a non-negative number, got nan"),
    ("[tool.tweenkit]\nmax_angle = 180.5", "[tool.tweenkit] max_angle: must be at most 180 degrees, got 180.5"),
    ("[tool.tweenkit]\nshell-distance = -1", "[tool.tweenkit] shell-distance: must be a positive number"),
    ('[tool.tweenkit]\nmethod = "bogus"', "[tool.tweenkit] method: must be one of auto, slerp, lerp, euler, got 'bogus'"),
    ('[tool.tweenkit]\neuler-order = "ABC"', "[tool.tweenkit] euler-order: must be one of XYZ, XZY"),
    ('[tool.tweenkit]\nstrict = "yes"', "[tool.tweenkit] strict: must be true or false, got 'yes'"),
    ("[tool.tweenkit]\nignore = 3", "[tool.tweenkit] ignore: must be a list of rule codes, got 3"),
    ('[tool.tweenkit]\nonly = ["NOPE"]', "[tool.tweenkit] only: unknown rule code 'NOPE'; `tweenkit rules` lists them"),
    ('[tool.tweenkit.severity]\nNOPE = "off"', "[tool.tweenkit.severity] NOPE: unknown rule code 'NOPE'"),
    ("[tool.tweenkit.severity]\nTWEENKIT_LONG_KEY_GAP = 3",
     "[tool.tweenkit.severity] TWEENKIT_LONG_KEY_GAP: must be one of error, warning, info, off, got 3"),
    ('[tool.tweenkit]\nseverity = "TWEENKIT_LONG_KEY_GAP"',
     "[tool.tweenkit] severity: expected CODE=LEVEL (error|warning|info|off), got 'TWEENKIT_LONG_KEY_GAP'"),
    ("[tool.tweenkit]\nseverity = 3", "[tool.tweenkit] severity: must be a table of CODE = LEVEL"),
    ("[tool.tweenkit]\nfsp = 30", "[tool.tweenkit] fsp: unknown setting; did you mean fps?"),
    ("[tool.tweenkit]\nmax_angel = 1", "[tool.tweenkit] max_angel: unknown setting; did you mean max_angle?"),
    ("[tool.tweenkit]\nmax-angel = 1", "[tool.tweenkit] max-angel: unknown setting; did you mean max-angle?"),
    ("[tool.tweenkit]\ncolour = 1", "[tool.tweenkit] colour: unknown setting; known: euler-order, fps, ignore,"),
    ("[tool.tweenkit]\nfps = 1\nfps = 2", "line 3, column 8: not valid TOML: Cannot overwrite a value"),
    ("[tool.tweenkit]\nmax-angle = 1\nmax_angle = 2", "[tool.tweenkit] max_angle: given twice (also as max-angle)"),
])
def test_refused_at_the_key(tmp_path, text, where):
    message = refusal(tmp_path, text + "\n")
    assert message.startswith(f"{tmp_path / 'pyproject.toml'}: {where}"), message


def test_the_file_is_named_as_found(tmp_path, monkeypatch):
    (tmp_path / "pyproject.toml").write_text("[tool.tweenkit]\nfps = 0\n")
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=r"^pyproject.toml: \[tool.tweenkit\] fps: "):
        load_defaults()
    monkeypatch.chdir(tmp_path / "sub")  # found in a parent: its whole path
    with pytest.raises(InputError, match=r"^/.*/pyproject.toml: \[tool.tweenkit\] fps: "):
        load_defaults()


def test_a_bad_flag_still_names_the_flag():
    with pytest.raises(InputError.__mro__[1]) as info:  # UsageError, not InputError: a flag has no file
        options_from({}, {"fps": 0.0})
    assert str(info.value) == "`fps` must be a positive number, got 0.0"


def test_hostile_keys_and_values_are_shown_escaped_and_short():
    with pytest.raises(InputError) as info:
        settings({"\x1b[2J": 1})
    assert "'\\x1b[2J'" in str(info.value) and "\x1b" not in str(info.value)
    with pytest.raises(InputError) as info:
        settings({"method": "x" * 10 ** 6})
    assert len(str(info.value)) < 200


@pytest.mark.parametrize("text, says", [
    (b"a = '\xff'\n", "line 1: not UTF-8 text"),
    ("a = " + "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), "line 1: brackets nested more than 16 deep"),
    ("x = 1\n" + ".".join(["a"] * (MAX_DEPTH + 1)) + " = 1", "line 2: a dotted key of more than 16 parts"),
    ("[" + ".".join(['"a"'] * (MAX_DEPTH + 1)) + "]", "line 1: a dotted key of more than 16 parts"),
    ("a = 1\n" * (MAX_BYTES // 6 + 1), "larger than 128 KiB"),
    # the dots of an unterminated string are not taken for a dotted key: tomllib says what is wrong
    ('a = "unterminated.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a', "end of file: not valid TOML: Unterminated string"),
    ('a = """x' + ".y" * 40, "end of file: not valid TOML: Unterminated string"),
])
def test_toml_bounds_and_errors(tmp_path, text, says):
    path = tmp_path / "p.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(InputError) as info:
        read_toml(path, "p.toml")
    assert str(info.value).startswith(f"p.toml: {says}"), str(info.value)


def test_within_bounds_is_read(tmp_path):
    """Nesting, dotted keys and dots inside strings and comments up to the bounds are plain TOML."""
    path = tmp_path / "p.toml"
    text = ("a = " + "[" * MAX_DEPTH + "]" * MAX_DEPTH + "\n"
            + ".".join(["k"] * MAX_DEPTH) + " = 'x.x.x.x.x.x.x.x.x.x.x.x.x.x.x.x.x.x.x.x'  # a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a\n"
            + 'm = """\n[[[[[[[[[[[[[[[[[[[[ "" a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a """"\n'
            + "l = '''\n{{{{{{{{{{{{{{{{{{{{{{{{ ''''\n")
    path.write_text(text)
    data = read_toml(path, "p.toml")
    assert data["k"]["k"]["k"]["k"]["k"]["k"]["k"]["k"]["k"]["k"]["k"]["k"]["k"]["k"]["k"]["k"].startswith("x.x")
    assert data["m"].endswith('a.a "') and data["l"].endswith("{ '")
