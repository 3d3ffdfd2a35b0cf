"""World matrices through the hierarchy: the level-by-level stack against a per-node chain."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tweenkit.model.curves import Track
from tweenkit.model.pose import roots, topological, world_matrices, world_plan, world_stack
from tweenkit.model.scene import Node, Scene


def _chain_reference(scene: Scene, tracks: dict, t: np.ndarray, node: int) -> np.ndarray:
    """W = M_root ... M_parent M_node, each M = T R S (or the authored matrix), per sample."""
    n = scene.nodes[node]
    animated = any((node, p) in tracks for p in ("translation", "rotation", "scale"))
    if n.matrix is not None and not animated:
        local = np.broadcast_to(n.matrix, (len(t), 4, 4))
    else:
        def part(path, rest):
            tr = tracks.get((node, path))
            return tr.evaluate(t) if tr is not None else np.broadcast_to(rest, (len(t), len(rest)))
        tra, rot, sca = part("translation", n.translation), part("rotation", n.rotation), part("scale", n.scale)
        local = np.zeros((len(t), 4, 4))
        local[:, :3, :3] = Rotation.from_quat(rot).as_matrix() * sca[:, None, :]
        local[:, :3, 3] = tra
        local[:, 3, 3] = 1.0
    return local if n.parent is None else _chain_reference(scene, tracks, t, n.parent) @ local


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.integers(0, 10_000), st.integers(1, 12))
def test_world_stack_equals_the_per_node_chain(seed, count):
    rng = np.random.default_rng(seed)
    parents = [None] + [int(rng.integers(-1, i)) for i in range(1, count)]
    nodes = [Node(index=i, name=f"n{i}", parent=None if p is None or p < 0 else p,
                  translation=rng.normal(size=3), rotation=Rotation.random(random_state=seed + i).as_quat(),
                  scale=rng.uniform(0.5, 2.0, 3)) for i, p in enumerate(parents)]
    for n in nodes:
        if n.parent is not None:
            nodes[n.parent].children.append(n.index)
        if rng.random() < 0.2:   # an authored matrix, with shear
            n.matrix = np.vstack([np.hstack([rng.normal(size=(3, 3)), rng.normal(size=(3, 1))]), [[0, 0, 0, 1]]])
    scene = Scene(path="s", format="test", nodes=nodes, animations=[])
    tracks = {}
    for n in nodes:
        for path, width in (("translation", 3), ("rotation", 4), ("scale", 3)):
            if rng.random() < 0.4:
                times = np.sort(rng.uniform(0, 2, 5))
                values = Rotation.random(5, random_state=seed).as_quat() if width == 4 else rng.normal(size=(5, 3))
                tracks[(n.index, path)] = Track(times, values, "LINEAR", width == 4)
    t = np.linspace(-0.1, 2.1, 17)
    wanted = sorted(rng.choice(count, size=max(1, count // 2), replace=False).tolist())
    row, stack = world_stack(scene, tracks, t, wanted)
    got = world_matrices(scene, tracks, t, wanted)
    row_planned, planned = world_stack(scene, tracks, t, wanted, plan=world_plan(scene, wanted))
    assert row_planned == row and np.array_equal(planned, stack)
    # Still ancestors folded into offsets: the same matrices for every wanted node, fewer rows.
    folded_plan = world_plan(scene, wanted, moving={k[0] for k in tracks})
    row_f, folded = world_stack(scene, tracks, t, wanted, plan=folded_plan)
    assert set(wanted) <= set(row_f) <= set(row)
    for node in wanted:
        ref = _chain_reference(scene, tracks, t, node)
        assert np.allclose(stack[row[node]], ref, atol=1e-9 * max(1.0, np.abs(ref).max()))
        assert np.array_equal(got[node], stack[row[node]])
        assert np.allclose(folded[row_f[node]], ref, atol=1e-9 * max(1.0, np.abs(ref).max()))


def _chain(n: int, rng) -> Scene:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    moves = rng.normal(size=(n, 3)) * 0.01
    nodes = [Node(index=i, name="", parent=i - 1 if i else None, children=[i + 1] if i + 1 < n else [],
                  translation=moves[i], rotation=q[i]) for i in range(n)]
    return Scene(path="s", format="test", nodes=nodes, animations=[])


def test_a_deep_chain_folds_to_its_moving_and_measured_nodes():
    """20,000 deep (far past Python's call stack) with two animated nodes: three rows, the
    still runs between them one constant offset each, and the last node's matrix equals the
    product of every local transform down the chain."""
    rng = np.random.default_rng(5)
    n = 20_000
    scene = _chain(n, rng)
    tracks = {(k, "rotation"): Track(np.array([0.0, 1.0]), Rotation.random(2, random_state=k).as_quat(), "LINEAR", True)
              for k in (7_000, 13_000)}
    t = np.array([0.0, 0.25, 1.0])
    plan = world_plan(scene, [n - 1], moving={7_000, 13_000})
    assert plan.order == [7_000, 13_000, n - 1] and len(plan.levels) == 2
    row, stack = world_stack(scene, tracks, t, [n - 1], plan=plan)
    local = np.zeros((n, len(t), 4, 4))
    local[:, :, :3, :3] = Rotation.from_quat([x.rotation for x in scene.nodes]).as_matrix()[:, None]
    local[:, :, :3, 3] = np.array([x.translation for x in scene.nodes])[:, None]
    local[:, :, 3, 3] = 1.0
    for (k, _), tr in tracks.items():
        local[k, :, :3, :3] = Rotation.from_quat(tr.evaluate(t)).as_matrix()
    expect = np.eye(4)
    for m in local:   # the plain chain product, top first
        expect = expect @ m
    assert np.allclose(stack[row[n - 1]], expect, atol=1e-9)


def test_topological_and_roots_walk_any_depth():
    scene = _chain(50_000, np.random.default_rng(0))
    assert topological(scene) == list(range(50_000))
    assert set(roots(scene)) == {0}
