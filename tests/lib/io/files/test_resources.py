"""URI containment and safe reads (tweenkit.io.files.resources): the glTF's folder is the root,
only regular files are read, and never more than byteLength."""
from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tweenkit.errors import InputError
from tweenkit.io.files import resources as R


@pytest.fixture
def tree(tmp_path):
    """``in/a.gltf`` (the file URIs belong to), ``in/a.bin``, ``in/sub/t.png``, ``out/secret.txt``."""
    (tmp_path / "in" / "sub").mkdir(parents=True)
    (tmp_path / "out").mkdir()
    (tmp_path / "in" / "a.gltf").write_text("{}")
    (tmp_path / "in" / "a.bin").write_bytes(bytes(range(64)))
    (tmp_path / "in" / "sub" / "t.png").write_bytes(b"png")
    (tmp_path / "out" / "secret.txt").write_text("secret")
    return tmp_path


def refused(tree, uri, text, **kw):
    with pytest.raises(InputError) as e:
        R.read(tree / "in" / "a.gltf", uri, "/images/0/uri", **kw)
    assert e.value.where.startswith("/images/0") and str(tree / "in" / "a.gltf") in str(e.value)
    assert text in str(e.value)
    return e.value


@pytest.mark.parametrize("uri, text", [
    ("/etc/passwd", "is an absolute path"),
    ("/proc/self/environ", "is an absolute path"),
    ("file:///etc/passwd", "is an absolute path"),
    ("file://otherhost/etc/passwd", "names another host"),
    ("https://example.com/a.bin", "never fetches"),
    ("../out/secret.txt", "leads outside"),
    ("%2e%2e/out/secret.txt", "leads outside"),
    ("sub/../../out/secret.txt", "leads outside"),
    ("a.bin%00.png", "is not a file name"),
    ("missing.bin", "No such file"),
])
def test_uris_that_lead_out_are_refused(tree, uri, text):
    refused(tree, uri, text)


def test_relative_uris_inside_read(tree):
    f = tree / "in" / "a.gltf"
    assert R.read(f, "sub/t.png", "/images/0/uri") == b"png"
    assert R.read(f, "sub/../sub/t%2Epng", "/images/0/uri") == b"png"
    assert R.resolve(f, "sub/t.png", "") == (tree / "in" / "sub" / "t.png").resolve()


def test_symlinks_are_resolved_before_the_check(tree):
    inside = tree / "in"
    (inside / "leak.png").symlink_to(tree / "out" / "secret.txt")
    (inside / "dir").symlink_to(tree / "out", target_is_directory=True)
    (inside / "ok.png").symlink_to(inside / "sub" / "t.png")
    refused(tree, "leak.png", "leads outside")
    refused(tree, "dir/secret.txt", "leads outside")
    assert R.read(inside / "a.gltf", "ok.png", "/images/0/uri") == b"png"


def test_a_trusted_root_widens_the_tree(tree, monkeypatch):
    f = tree / "in" / "a.gltf"
    assert R.read(f, "../out/secret.txt", "/images/0/uri", uri_root=tree) == b"secret"
    assert R.read(f, str(tree / "out" / "secret.txt"), "/images/0/uri", uri_root=tree) == b"secret"
    refused(tree, "/etc/hostname", "leads outside", uri_root=tree)
    monkeypatch.setenv(R.URI_ROOT_ENV, str(tree))
    assert R.read(f, "../out/secret.txt", "/images/0/uri") == b"secret"


def test_only_regular_files_are_read_and_nothing_blocks(tree):
    inside = tree / "in"
    os.mkfifo(inside / "pipe.bin")
    (inside / "zero.bin").symlink_to("/dev/zero")
    done = []

    def attempt():
        try:
            R.read(inside / "a.gltf", "pipe.bin", "/buffers/0/uri", length=16)
        except InputError as exc:
            done.append(str(exc))

    t = threading.Thread(target=attempt, daemon=True)
    t.start()
    t.join(10)
    assert done and "is a FIFO, not a regular file" in done[0]
    refused(tree, "zero.bin", "leads outside")   # /dev is outside the folder
    refused(tree, "zero.bin", "is a character device, not a regular file", uri_root="/")
    refused(tree, "sub", "is a folder, not a regular file")


def test_reads_stop_at_byte_length(tree):
    f = tree / "in" / "a.gltf"
    assert R.read(f, "a.bin", "/buffers/0/uri", length=10) == bytes(range(10))
    with pytest.raises(InputError) as e:
        R.read(f, "a.bin", "/buffers/0/uri", length=65)
    assert e.value.where == "/buffers/0/byteLength" and "holds 64 bytes, byteLength says 65" in str(e.value)


def test_large_buffers_are_mapped_exactly(tree, monkeypatch):
    monkeypatch.setattr(R, "MAP_MIN_BYTES", 8)
    got = R.read(tree / "in" / "a.gltf", "a.bin", "/buffers/0/uri", length=40)
    assert len(got) == 40 and bytes(got) == bytes(range(40))


def test_input_files_must_be_regular(tree):
    os.mkfifo(tree / "in" / "x.gltf")
    with pytest.raises(InputError, match="is a FIFO, not a regular file"):
        R.open_input(tree / "in" / "x.gltf")
    with pytest.raises(InputError, match="is a character device"):
        R.check_input(Path("/dev/null"))


_ALPHABET = st.sampled_from(list("ab./%2eEfF:\\~ ") + ["..", "%2e%2e", "%2F", "/", "file:", "%00", "é", "%ff"])


@settings(max_examples=400, deadline=None)
@given(st.lists(_ALPHABET, min_size=0, max_size=12).map("".join))
def test_fuzz_a_uri_either_resolves_inside_or_is_refused(tmp_path_factory, uri):
    root = tmp_path_factory.getbasetemp() / "fuzzroot"
    (root / "in").mkdir(parents=True, exist_ok=True)
    f = root / "in" / "a.gltf"
    try:
        p = R.resolve(f, uri, "/buffers/0/uri")
    except InputError as exc:
        assert exc.where == "/buffers/0/uri" and "\n" not in str(exc)
        return
    real = (root / "in").resolve()
    assert p == real or real in p.parents
