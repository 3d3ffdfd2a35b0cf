"""Running out of memory anywhere in a command is one line naming the input, exit 2."""
from __future__ import annotations

from helpers import rotation_file, run_cli


def test_out_of_memory_names_the_input(tmp_path, capsys, monkeypatch):
    import tweenkit.pipelines.reduce as reduce_op

    src = rotation_file(tmp_path, "walk.gltf")

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(reduce_op, "reduce_scene", exhausted)
    code, out, err = run_cli(capsys, "reduce", src, "-o", tmp_path / "out.gltf")
    assert code == 2
    assert err.count("\n") == 1 and f"{src}: out of memory" in err, err
    assert not (tmp_path / "out.gltf").exists()
    # The next run in this process does not name the previous run's input.
    monkeypatch.setattr(reduce_op, "reduce_scene", exhausted)
    other = rotation_file(tmp_path, "run.gltf")
    code, out, err = run_cli(capsys, "reduce", other, "-o", tmp_path / "out.gltf")
    assert str(other) in err and str(src) not in err, err
