"""repr(scene) is one summary line (the dataclass repr printed every key array), and
dir(tweenkit) is the public API."""
from __future__ import annotations

from pathlib import Path

import tweenkit as tk

TANK = Path(__file__).resolve().parents[3] / "samples" / "tank.gltf"


def test_scene_repr_is_one_summary_line():
    scene = tk.load(TANK)
    keys = sum(len(c.track.times) for a in scene.animations for c in a.channels)
    channels = sum(len(a.channels) for a in scene.animations)
    text = repr(scene)
    assert "\n" not in text and len(text) < 200 and "array" not in text
    assert text == (f"<Scene {str(TANK)!r} (gltf): {len(scene.nodes)} nodes, {len(scene.animations)} animations, "
                    f"{channels} channels, {keys} keys, "
                    f"{max(a.end - a.start for a in scene.animations):g} s>")


def test_dir_lists_the_public_api_once():
    tk.load  # imported on first use: then it is a module global too, and must not be listed twice
    names = dir(tk)
    assert names == sorted(set(names)) and set(tk.__all__) <= set(names)
    assert not {"_EXPORTS", "annotations", "importlib"} & set(names)
    assert all(n in tk.__all__ or n == "__version__" for n in names)
