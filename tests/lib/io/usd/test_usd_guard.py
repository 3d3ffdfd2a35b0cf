"""The bounded child read of binary USD layers (:mod:`tweenkit.io.usd.guard`)."""
from __future__ import annotations

import struct

import pytest

from helpers import require_module

require_module("pxr")

from hostile.usd_bounds_cases import _section_huge, _section_outside, _toc_moved, _value_byte, mutated, small_crate  # noqa: E402
from tweenkit.errors import InputError  # noqa: E402
from tweenkit.io.usd import guard as G  # noqa: E402


def test_an_intact_crate_passes_and_is_guarded_once(tmp_path, monkeypatch):
    path = tmp_path / "ok.usdc"
    small_crate(path)
    with open(path, "rb") as f:
        assert G.crate_problem(f, path.stat().st_size) is None
    G.preflight(path)
    calls = []
    monkeypatch.setattr(G, "_run_child", lambda *a: calls.append(a))
    G.preflight(path)  # same size and mtime: not read again in this process
    assert calls == []


def test_text_layers_are_not_guarded(tmp_path, monkeypatch):
    path = tmp_path / "a.usda"
    path.write_text("#usda 1.0\n")
    monkeypatch.setattr(G, "_run_child", lambda *a: pytest.fail("a text layer reached the child"))
    G.preflight(path)
    assert G.binary_kind(path) is None


@pytest.mark.parametrize("change, says", [(_toc_moved, "table of contents declares"),
                                          (_section_outside, "section 'SPECS' starts at offset")])
def test_the_table_of_contents_must_fit_the_file(tmp_path, change, says):
    path = mutated(tmp_path, "bad.usdc", change)
    with pytest.raises(InputError) as e:
        G.preflight(path)
    assert says in str(e.value) and str(path) in str(e.value)


def test_a_section_size_past_the_end_is_left_to_the_bounded_read(tmp_path):
    path = mutated(tmp_path, "big.usdc", _section_huge)
    with open(path, "rb") as f:
        assert G.crate_problem(f, path.stat().st_size) is None
    G.preflight(path)  # usd-core reads it (the size only feeds madvise)


def test_a_short_or_misplaced_table_is_refused(tmp_path):
    path = tmp_path / "short.usdc"
    path.write_bytes(G.CRATE_MAGIC + bytes(20))
    with open(path, "rb") as f:
        assert "shorter than" in G.crate_problem(f, 28)
    data = bytearray(small_crate(tmp_path / "x.usdc"))
    struct.pack_into("<q", data, 16, len(data) + 100)
    path.write_bytes(bytes(data))
    with open(path, "rb") as f:
        assert "outside the file" in G.crate_problem(f, len(data))


def test_a_reader_crash_is_one_error_naming_the_file(tmp_path):
    path = mutated(tmp_path, "crash.usdc", _value_byte)
    with pytest.raises(InputError) as e:
        G.preflight(path)
    assert str(e.value).startswith(f"{path}: USD cannot read it: its reader crashed")


def test_the_memory_bound_holds_in_the_child(tmp_path, monkeypatch):
    """An allocation past the bound fails in the child, not in tweenkit's process."""
    path = tmp_path / "ok.usdc"
    small_crate(path)
    # Crafted files that blow memory also pass the table check; here the child is made to
    # allocate 8 GiB itself, which its address-space limit must stop.
    monkeypatch.setattr(G, "_CHILD", G._CHILD.replace("try:\n    stage", "try:\n    b'x' * (8 << 30)\n    stage", 1))
    with pytest.raises(InputError) as e:
        G.preflight(path)
    assert "needs more than 512 MiB of memory" in str(e.value) and G.MEMORY_ENV in str(e.value)


def test_budgets_scale_with_the_file(monkeypatch):
    monkeypatch.delenv(G.MEMORY_ENV, raising=False)
    assert G.memory_budget(0) == G.BASE_MEMORY
    assert G.memory_budget(32_000_000) == G.BASE_MEMORY + 64 * 32_000_000
    assert G.time_budget(10_000_000) == G.BASE_SECONDS + 20.0
    monkeypatch.setenv(G.MEMORY_ENV, "4096")
    assert G.memory_budget(0) == 4096 << 20


def test_text_nesting_counts_brackets_outside_strings_assets_and_comments():
    shallow = G.MAX_TEXT_DEPTH // 2
    hidden = (b'#usda 1.0\n(\n    doc = """' + b"(" * 5000 + b'"""\n    string s = "' + b"[" * 5000 + b'"\n'
              b"    asset a = @" + b"{" * 5000 + b"@\n)\n# " + b"(" * 5000 + b"\n")
    assert G.text_problem(hidden) is None
    assert G.text_problem(b"(" * shallow + b")" * shallow) is None
    deep = b'#usda 1.0\n"(("\n' + b"[" * (G.MAX_TEXT_DEPTH + 1) + b"]" * (G.MAX_TEXT_DEPTH + 1)
    problem = G.text_problem(deep)
    assert problem is not None and problem.startswith(f"line 3: brackets nest {G.MAX_TEXT_DEPTH + 1:,} deep")
    # a closer inside a string does not hide nesting either
    assert G.text_problem(b'")))"' + b"{" * (G.MAX_TEXT_DEPTH + 5)) is not None


def test_a_deeply_nested_text_layer_is_refused_naming_the_file(tmp_path):
    from hostile.usd_text_cases import nested_defs

    path = tmp_path / "deep.usda"
    path.write_bytes(nested_defs(G.MAX_TEXT_DEPTH + 10))
    with pytest.raises(InputError, match=rf"deep\.usda: not read as USD text: line \d+: brackets nest {G.MAX_TEXT_DEPTH + 10 + 2:,} deep"):  # + the layer's ( ) and the innermost op's { }
        G.preflight(path)
