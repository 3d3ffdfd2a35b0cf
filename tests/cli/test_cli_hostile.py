"""Hostile files and faults through the real command: nothing read from outside the input's
folder, nothing of the user's overwritten, nothing left behind, no read that blocks."""
from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT, make_scene, require, rotation_file, run_cli

PNG = bytes.fromhex("89504e470d0a1a0a0000000d4948445200000001000000010806000000"
                    "1f15c4890000000d49444154789c6360000002000154a24f5d0000000049454e44ae426082")


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT / "lib"), str(ROOT / "cli"), e.get("PYTHONPATH", "")])
    return e


def tweenkit(*args, timeout=120, cwd=None):
    """The CLI in its own process (a hang fails the test instead of the suite)."""
    return subprocess.run([sys.executable, "-m", "tweenkit_cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=env(), cwd=cwd)


def with_images(tmp_path, name, uris, folder="in"):
    """``folder/name``: the rotation file with one image (and texture) per URI."""
    d = tmp_path / folder
    d.mkdir(exist_ok=True)

    def edit(doc):
        doc["images"] = [{"uri": u, "mimeType": "image/png"} for u in uris]
        doc["textures"] = [{"source": i} for i in range(len(uris))]
        doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": i}}} for i in range(len(uris))]

    return rotation_file(d, name, edit=edit)


def leftovers(folder: Path):
    return sorted(p.name for p in folder.rglob(".*") if p.suffix in (".tmp", ".bak"))


def one_line(err: str, *texts):
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for t in texts:
        assert t in err, err


@pytest.mark.parametrize("uri", ["/etc/passwd", "/proc/self/environ", "file:///etc/passwd", "../secret.png"])
@pytest.mark.parametrize("out", ["x.glb", "x.gltf"])
def test_images_outside_the_folder_are_refused(tmp_path, capsys, uri, out):
    (tmp_path / "secret.png").write_bytes(b"secret")
    src = with_images(tmp_path, "a.gltf", [uri])
    code, stdout, err = run_cli(capsys, "resample", src, "-o", tmp_path / "in" / out)
    assert code == 2 and stdout == ""
    one_line(err, str(src), "/images/0/uri", repr(uri), "--uri-root")
    assert not (tmp_path / "in" / out).exists() and not leftovers(tmp_path)


def test_a_symlink_leading_out_is_refused(tmp_path, capsys):
    (tmp_path / "secret.txt").write_text("secret")
    src = with_images(tmp_path, "a.gltf", ["tex.png"])
    (tmp_path / "in" / "tex.png").symlink_to(tmp_path / "secret.txt")
    code, _, err = run_cli(capsys, "resample", src, "-o", tmp_path / "in" / "x.glb")
    assert code == 2
    one_line(err, "/images/0/uri", "leads outside")


def test_buffers_outside_the_folder_are_refused_by_every_command(tmp_path, capsys):
    src = rotation_file(tmp_path / "in" if (tmp_path / "in").mkdir() is None else None, "a.gltf")
    shutil.move(str(tmp_path / "in" / "a.bin"), tmp_path / "a.bin")
    doc = json.loads(src.read_text())
    doc["buffers"][0]["uri"] = str(tmp_path / "a.bin")
    src.write_text(json.dumps(doc))
    for args in (["resample", src, "-o", tmp_path / "x.glb"], ["check", src], ["gimbal", src], ["inspect", src],
                 ["compare", src, src], ["reduce", src, "-o", tmp_path / "x.glb"],
                 ["convert", src, tmp_path / "x.usda"]):
        code, out, err = run_cli(capsys, *args)
        said = out + err if args[0] in ("check", "gimbal") else err   # check reports errors in its report
        assert code == 2, args
        assert "/buffers/0/uri" in said and "is an absolute path" in said, (args, out, err)
    assert not list(tmp_path.glob("x.*"))
    # A trusted tree lets it through, and the output stays in its own folder.
    code, _, err = run_cli(capsys, "resample", src, "-o", tmp_path / "out.gltf", "--uri-root", tmp_path)
    assert code == 0, err
    assert json.loads((tmp_path / "out.gltf").read_text())["buffers"][0]["uri"] == "out.bin"
    assert "TWEENKIT_URI_ROOT" not in os.environ  # one run only


def test_copied_images_never_overwrite_anything(tmp_path, capsys, validate):
    """``in/tex.png`` and ``b/tex.png`` differ; ``z/o.bin`` is an image named like the output's buffer."""
    (tmp_path / "b").mkdir()
    (tmp_path / "z").mkdir()
    (tmp_path / "in").mkdir()
    own, other, odd = PNG, PNG + b"\0other", PNG + b"\0odd"
    (tmp_path / "in" / "tex.png").write_bytes(own)
    (tmp_path / "b" / "tex.png").write_bytes(other)
    (tmp_path / "z" / "o.bin").write_bytes(odd)
    src = with_images(tmp_path, "a.gltf", ["tex.png", "../b/tex.png", "../z/o.bin", "../b/tex.png"])
    out = tmp_path / "in" / "o.gltf"
    code, _, err = run_cli(capsys, "resample", src, "-o", out, "--uri-root", tmp_path)
    assert code == 0, err
    doc = json.loads(out.read_text())
    uris = [img["uri"] for img in doc["images"]]
    assert uris[0] == "tex.png" and uris[1] == uris[3] and len(set(uris[:3])) == 3
    assert (tmp_path / "in" / "tex.png").read_bytes() == own            # the input's own image kept
    assert (tmp_path / "in" / uris[1]).read_bytes() == other
    assert (tmp_path / "in" / uris[2]).read_bytes() == odd
    assert doc["buffers"][0]["uri"] == "o.bin" and uris[2] != "o.bin"
    assert validate([out])[str(out)]["numErrors"] == 0
    # A second run writes the same names: identical files are reused, not renamed again.
    code, _, err = run_cli(capsys, "resample", src, "-o", out, "--uri-root", tmp_path)
    assert code == 0 and [i["uri"] for i in json.loads(out.read_text())["images"]] == uris


def test_images_do_not_follow_a_symlinked_subfolder_out(tmp_path, capsys):
    (tmp_path / "elsewhere").mkdir()
    src = with_images(tmp_path, "a.gltf", ["tex/t.png"])
    (tmp_path / "in" / "tex").mkdir()
    (tmp_path / "in" / "tex" / "t.png").write_bytes(PNG)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "tex").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    code, _, err = run_cli(capsys, "resample", src, "-o", tmp_path / "out" / "x.gltf")
    assert code == 0, err
    assert not list((tmp_path / "elsewhere").iterdir())
    uri = json.loads((tmp_path / "out" / "x.gltf").read_text())["images"][0]["uri"]
    assert (tmp_path / "out" / uri).read_bytes() == PNG and "/" not in uri


@pytest.mark.parametrize("command", ["resample", "check", "gimbal"])
def test_a_fifo_buffer_never_blocks(tmp_path, command):
    src = rotation_file(tmp_path, "a.gltf")
    os.unlink(tmp_path / "a.bin")
    os.mkfifo(tmp_path / "a.bin")
    args = [command, src] + (["-o", tmp_path / "x.glb"] if command == "resample" else [])
    proc = tweenkit(*args, timeout=60)
    said = proc.stdout + proc.stderr  # check's report names the bad file on stdout
    assert proc.returncode == 2
    assert "/buffers/0/uri" in said and "is a FIFO, not a regular file" in said


def test_a_fifo_or_device_input_never_blocks(tmp_path):
    os.mkfifo(tmp_path / "in.gltf")
    (tmp_path / "z.glb").symlink_to("/dev/zero")
    for src in (tmp_path / "in.gltf", tmp_path / "z.glb"):
        proc = tweenkit("check", src, timeout=60)
        assert proc.returncode == 2 and "not a regular file" in proc.stdout, proc.stdout


def test_a_batch_reports_the_bad_file_and_finishes_the_others(tmp_path):
    (tmp_path / "in").mkdir()
    rotation_file(tmp_path / "in", "good.gltf")
    bad = rotation_file(tmp_path / "in", "bad.gltf")
    doc = json.loads(bad.read_text())
    doc["buffers"][0]["uri"] = "pipe.bin"
    bad.write_text(json.dumps(doc))
    os.mkfifo(tmp_path / "in" / "pipe.bin")
    (tmp_path / "in" / "zero.bin").symlink_to("/dev/zero")
    proc = tweenkit("resample", tmp_path / "in", "-o", tmp_path / "out", timeout=120)
    assert proc.returncode == 2
    assert "bad.gltf" in proc.stderr and "FIFO" in proc.stderr
    assert (tmp_path / "out" / "good.gltf").is_file() and not (tmp_path / "out" / "bad.gltf").exists()


def test_a_view_past_its_buffer_is_refused_with_checks_code(tmp_path, capsys):
    src = rotation_file(tmp_path, "a.gltf", edit=lambda d: d["bufferViews"][0].update(byteLength=10 ** 6))
    code, out, err = run_cli(capsys, "check", src, "--format", "json")
    assert "BUFFER_VIEW_TOO_LONG" in {f["code"] for f in json.loads(out)["files"][0]["findings"]}
    for args in (["resample", src, "-o", tmp_path / "x.glb"], ["gimbal", src], ["compare", src, src],
                 ["reduce", src, "-o", tmp_path / "x.glb"], ["convert", src, tmp_path / "x.usda"]):
        code, _, err = run_cli(capsys, *args)
        assert code == 2 and "BUFFER_VIEW_TOO_LONG" in err and "/bufferViews/0" in err, (args, err)
    assert not list(tmp_path.glob("x.*"))


def test_an_unwritable_report_leaves_no_output(tmp_path, capsys):
    src = rotation_file(tmp_path, "a.gltf")
    (tmp_path / "plain").write_text("a file, not a folder")
    code, _, err = run_cli(capsys, "resample", src, "-o", tmp_path / "x.glb",
                           "--report", tmp_path / "plain" / "r.json")
    assert code == 2
    one_line(err, "r.json")
    assert not (tmp_path / "x.glb").exists() and not leftovers(tmp_path)


def test_an_earlier_output_survives_a_failed_run(tmp_path, capsys):
    src = rotation_file(tmp_path, "a.gltf")
    (tmp_path / "x.glb").write_bytes(b"earlier")
    (tmp_path / "plain").write_text("x")
    code, _, _ = run_cli(capsys, "resample", src, "-o", tmp_path / "x.glb", "--report", tmp_path / "plain" / "r")
    assert code == 2 and (tmp_path / "x.glb").read_bytes() == b"earlier"


_SIGNAL_RUN = """
import os, signal, sys
# The default disposition, whatever this test run inherited: `nohup` ignores SIGHUP and a
# background job of a non-interactive shell ignores SIGINT, and the CLI leaves ignored signals alone.
signal.signal(signal.{sig}, signal.SIG_DFL)
from tweenkit.io.files import atomic as files
real = files._write_pieces
def write_then_signal(fh, pieces):
    half = len(pieces) // 2
    real(fh, pieces[:half])
    os.kill(os.getpid(), signal.{sig})   # arrives mid-write, as from `kill`
    real(fh, pieces[half:])
files._write_pieces = write_then_signal
from tweenkit_cli.app import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP", "SIGINT"])
def test_a_signal_mid_write_leaves_nothing_behind(tmp_path, sig):
    src = make_scene(tmp_path, "big.glb", "--nodes", "60", "--keys", "200", "--seed", "3")
    out = tmp_path / "out"
    out.mkdir()
    (out / "x.glb").write_bytes(b"earlier")
    proc = subprocess.run([sys.executable, "-c", _SIGNAL_RUN.format(sig=sig), "resample", str(src), "-o",
                           str(out / "x.glb"), "--report", str(out / "r.json")],
                          capture_output=True, text=True, timeout=120, env=env())
    assert proc.returncode == 128 + getattr(signal, sig), proc.stderr
    one_line(proc.stderr, "nothing half-written was left")
    assert sorted(p.name for p in out.iterdir()) == ["x.glb"]
    assert (out / "x.glb").read_bytes() == b"earlier"


def test_a_full_disk_names_the_file_and_cleans_up(tmp_path, capsys, monkeypatch):
    """A simulated ENOSPC on every machine (see also the tmpfs test)."""
    src = rotation_file(tmp_path, "a.gltf")
    real = os.fsync

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setenv("TWEENKIT_FSYNC", "1")  # the simulated ENOSPC is at a durable write's fsync
    monkeypatch.setattr(os, "fsync", full)
    code, _, err = run_cli(capsys, "resample", src, "-o", tmp_path / "x.gltf")
    monkeypatch.setattr(os, "fsync", real)
    assert code == 2
    one_line(err, f"{tmp_path / 'x'}", "No space left on device")
    assert not list(tmp_path.glob("x.*")) and not leftovers(tmp_path)


@pytest.fixture
def tiny_disk(tmp_path):
    d = tmp_path / "disk"
    d.mkdir()
    require(shutil.which("mount") is not None
            and subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16k", "tmpfs", str(d)],
                               capture_output=True).returncode == 0,
            "cannot mount a tmpfs here (needs root); the simulated ENOSPC test covers the logic")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], capture_output=True)


def test_a_real_full_disk(tmp_path, tiny_disk):
    src = make_scene(tmp_path, "s.glb", "--nodes", "20", "--keys", "100", "--seed", "1")
    proc = tweenkit("resample", src, "-o", tiny_disk / "x.glb", "--report", tiny_disk / "r.json")
    assert proc.returncode == 2
    one_line(proc.stderr, str(tiny_disk / "x.glb"), "No space left on device")
    assert not list(tiny_disk.iterdir())
