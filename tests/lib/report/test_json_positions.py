"""tweenkit.report.json_positions: a JSON pointer's offset and line in the text, and
tweenkit.report.locations: relative paths and the lines of a .gltf's findings."""
from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tweenkit.report.json_positions import JsonPositions, pointer_tokens
from tweenkit.report.locations import finding_lines, pointer_lines, relative_path

DOC = {"asset": {"version": "2.0"}, "accessors": [{"count": 3}, {"count": 4, "max": [1.5]}],
       "animations": [{"name": "wave", "samplers": [{"input": 0, "output": 1}],
                       "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}]}]}


def _pointers(value, prefix=""):
    """Every pointer into ``value``, with the value it names."""
    yield prefix, value
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for k, v in items:
        yield from _pointers(v, f"{prefix}/{str(k).replace('~', '~0').replace('/', '~1')}")


def test_lines_of_a_pretty_printed_document():
    text = json.dumps(DOC, indent=2)
    lines = text.splitlines()
    pos = JsonPositions(text)
    n = pos.line("/animations/0/samplers/0/input")
    assert lines[n - 1].strip() == '"input": 0,'
    assert lines[pos.line("/accessors/1/max/0") - 1].strip() == "1.5"
    assert lines[pos.line("/accessors/1") - 1].strip() == "{"            # an element: its opening brace
    assert lines[pos.line("/accessors/1") - 2].strip() == "},"           # ... after the first one's end
    assert pos.line("") == 1 and pos.line("/asset") == 2


def test_offsets_point_at_the_named_value_on_one_line():
    text = json.dumps(DOC)
    pos = JsonPositions(text)
    decoder = json.JSONDecoder()
    for pointer, value in _pointers(DOC):
        assert decoder.raw_decode(text, pos.offset(pointer))[0] == value, pointer
        assert pos.line(pointer) == 1


_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=4),
    max_leaves=20)


@settings(max_examples=80, deadline=None)
@given(_json, st.sampled_from([None, 1, 3, "\t"]))
def test_every_pointer_of_any_document_finds_its_value(doc, indent):
    text = json.dumps(doc, indent=indent)
    pos = JsonPositions(text)
    decoder = json.JSONDecoder()
    for pointer, value in _pointers(doc):
        off = pos.offset(pointer)
        assert off is not None, pointer
        assert json.dumps(decoder.raw_decode(text, off)[0]) == json.dumps(value)
        assert pos.line(pointer) == text.count("\n", 0, off) + 1


def test_escaped_tokens_repeated_keys_and_a_bom():
    text = '\ufeff{"a/b": {"m~n": [10, 20]},\n "k": 1,\n "k": 2}'
    pos = JsonPositions(text)
    assert text[pos.offset("/a~1b/m~0n/1"):].startswith("20")
    assert text[pos.offset("/k"):].startswith("2") and pos.line("/k") == 3   # the last one, as json.loads
    assert pointer_tokens("/a~1b/m~0n") == ["a/b", "m~n"] and pointer_tokens("") == []


@pytest.mark.parametrize("pointer", ["/nope", "/accessors/9", "/accessors/x", "/accessors/-1",
                                     "/asset/version/0", "no-slash", "/accessors/0/count/1"])
def test_pointers_that_do_not_resolve_have_no_position(pointer):
    assert JsonPositions(json.dumps(DOC, indent=1)).line(pointer) is None


@pytest.mark.parametrize("text", ["{", '{"a": [1, 2', '{"a" 1}', '{"a": 1 "b": 2}', "", '{"a": [1 2]}'])
def test_broken_json_has_no_position(text):
    assert JsonPositions(text).line("/a/1") is None


def test_relative_path(tmp_path):
    inside = tmp_path / "sub" / "a b.gltf"
    assert relative_path(inside, tmp_path) == "sub/a b.gltf"
    assert relative_path(tmp_path.parent / "x.glb", tmp_path) is None
    assert relative_path(tmp_path / ".." / tmp_path.name / "y.glb", tmp_path) == "y.glb"


def test_pointer_lines_only_for_gltf_text(tmp_path):
    gltf = tmp_path / "a.gltf"
    gltf.write_text(json.dumps(DOC, indent=2))
    lines = pointer_lines(gltf, ["/animations/0/samplers/0/output", "/nope", ""])
    assert list(lines) == ["/animations/0/samplers/0/output"]
    assert gltf.read_text().splitlines()[lines["/animations/0/samplers/0/output"] - 1].strip() == '"output": 1'
    glb = tmp_path / "a.glb"
    glb.write_bytes(b"glTF" + json.dumps(DOC).encode())
    assert pointer_lines(glb, ["/asset"]) == {}
    assert pointer_lines(tmp_path / "missing.gltf", ["/asset"]) == {}
    (tmp_path / "latin.gltf").write_bytes(b'{"asset": "\xe9"}')
    assert pointer_lines(tmp_path / "latin.gltf", ["/asset"]) == {}


def test_finding_lines_use_the_channel_when_there_is_no_pointer(tmp_path):
    from tweenkit.pipelines.check import FileResult
    from tweenkit.rules import Finding

    gltf = tmp_path / "a.gltf"
    gltf.write_text(json.dumps(DOC, indent=2))
    r = FileResult(str(gltf), "failed", findings=[Finding("X", "error", "m", channel="/animations/0/channels/0")])
    line = finding_lines(r)["/animations/0/channels/0"]
    assert gltf.read_text().splitlines()[line - 1].strip() == "{"
    assert finding_lines(FileResult(str(gltf), "passed")) == {}
