"""What a scene animates, as plain data (the ``inspect`` command's report)."""
from __future__ import annotations

import numpy as np

from tweenkit.model.scene import Scene


def _fps(dts: np.ndarray) -> tuple[float | None, bool]:
    dts = dts[dts > 0]
    if len(dts) == 0:
        return None, True
    med = float(np.median(dts))
    uniform = bool(np.all(np.abs(dts - med) <= 1e-3 * med + 1e-6))
    return round(1.0 / med, 3), uniform


def describe(scene: Scene) -> dict:
    """Animations, channels per path, interpolations, key counts, durations (seconds),
    estimated source fps (1 / median key spacing) and node names."""
    anims = []
    for a in scene.animations:
        dts = np.concatenate([np.diff(c.track.times) for c in a.channels] or [np.zeros(0)])
        fps, uniform = _fps(dts)
        by_path: dict[str, int] = {}
        for c in a.channels:
            by_path[c.path] = by_path.get(c.path, 0) + 1
        anims.append({
            "animation": a.label, "index": a.index,
            "start": a.start, "end": a.end, "duration": a.end - a.start,
            "estimated_fps": fps, "uniform_keys": uniform,
            "channels_by_path": by_path,
            "keys": int(sum(c.track.keys for c in a.channels)),
            "channels": [{
                "node": scene.node_name(c.node), "node_index": c.node, "path": c.path,
                "interpolation": c.track.interpolation, "keys": c.track.keys,
                "start": c.track.start, "end": c.track.end,
                "pointer": c.pointer, "where": c.where,
            } for c in a.channels],
            "passthrough": [{"where": p.where, "target": p.target, "reason": p.reason} for p in a.passthrough],
        })
    return {"file": str(scene.path), "format": scene.format,
            "nodes": [scene.node_name(n.index) for n in scene.nodes], "animations": anims}
