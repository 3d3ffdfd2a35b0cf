"""convert's glTF -> USD planning that needs no stage: a skin's joint span against the walk
to the root from every joint that it replaces."""
from __future__ import annotations

import numpy as np
import pytest

from tweenkit.io.convert.usd_from_gltf import _joint_span
from tweenkit.model.pose import topological
from tweenkit.model.scene import Node, Scene


def _walked(nodes, joints):
    """The definition: chains from each joint to its root, their deepest common node, and the
    chain nodes below the skeleton's parent."""
    def chain(i):
        c = []
        while i is not None:
            c.append(i)
            i = nodes[i].parent
        return c
    chains = [chain(j) for j in joints]
    common = set(chains[0]).intersection(*map(set, chains[1:]))
    lca = next((i for i in chains[0] if i in common), None)
    parent = nodes[lca].parent if lca in joints else lca
    members = set()
    for c in chains:
        for i in c:
            if i == parent:
                break
            members.add(i)
    return lca, parent, members


@pytest.mark.parametrize("seed", range(40))
def test_joint_span_is_the_walk_from_every_joint(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 30))
    parents = [None] + [None if rng.random() < 0.15 else int(rng.integers(0, i)) for i in range(1, n)]
    nodes = [Node(index=i, name="", parent=p) for i, p in enumerate(parents)]
    for x in nodes:
        if x.parent is not None:
            nodes[x.parent].children.append(x.index)
    joints = sorted(rng.choice(n, size=int(rng.integers(1, n + 1)), replace=False).tolist())
    order = topological(Scene(path="s", format="test", nodes=nodes, animations=[]))
    assert _joint_span(nodes, order, joints) == _walked(nodes, joints)
