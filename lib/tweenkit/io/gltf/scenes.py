"""A glTF document's scenes: ``scene``, ``scenes`` and each scene's root ``nodes``, checked
in one place.

:func:`scene_problems` lists what is wrong with them under the Khronos validator's own
codes and pointers; ``check``'s document rules report every one as a finding, and
:func:`default_roots` refuses the first with an :class:`~tweenkit.errors.InputError` (the
reader the unreadable ones, a conversion every one). The raw JSON may hold any value of any type.
"""
from __future__ import annotations

from itertools import chain
from typing import Iterator, NamedTuple

from tweenkit.errors import InputError


class SceneProblem(NamedTuple):
    """One problem: the validator's ``code``, the JSON ``pointer`` and the ``message``."""

    code: str
    pointer: str
    message: str


def _kind(value) -> str:
    return {dict: "an object", list: "an array", str: "a string", bool: "a boolean",
            type(None): "null"}.get(type(value), "a number")


def _show(value) -> str:
    return repr(value)[:40]


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def scene_problems(raw: dict, *, listing: bool = True) -> Iterator[SceneProblem]:
    """Every problem with ``raw``'s scenes, in file order, as the validator reports them:
    ``TYPE_MISMATCH`` (a ``scenes`` that is not an array of objects, a ``nodes`` that is not
    an array, a ``scene`` that is not an integer), ``INVALID_INDEX`` (a negative or
    non-integer node index), ``UNRESOLVED_REFERENCE`` (a node or scene that does not exist),
    ``DUPLICATE_ELEMENTS`` (a node listed twice in one scene) and ``SCENE_NON_ROOT_NODE``
    (a listed node that has a parent); without ``listing``, only the :data:`UNREADABLE` ones
    (the parent test reads every node's children)."""
    nodes = raw.get("nodes")
    n_nodes = len(nodes) if isinstance(nodes, list) else 0
    has_parent = None   # built on first need: every child index any node lists
    scenes = raw.get("scenes")
    if scenes is not None and not isinstance(scenes, list):
        yield SceneProblem("TYPE_MISMATCH", "/scenes", f"expected an array of scenes, got {_kind(scenes)}")
    for si, scene in enumerate(scenes if isinstance(scenes, list) else []):
        where = f"/scenes/{si}"
        if not isinstance(scene, dict):
            yield SceneProblem("TYPE_MISMATCH", where, f"expected a scene object, got {_kind(scene)}")
            continue
        roots = scene.get("nodes")
        if roots is None:
            continue
        if not isinstance(roots, list):
            yield SceneProblem("TYPE_MISMATCH", f"{where}/nodes", f"expected an array of node indices, "
                                                                  f"got {_kind(roots)} {_show(roots)}")
            continue
        seen: set[int] = set()
        for k, i in enumerate(roots):
            p = f"{where}/nodes/{k}"
            if not _is_int(i) or i < 0:
                yield SceneProblem("INVALID_INDEX", p, f"expected a node index (an integer ≥ 0), got {_show(i)}")
            elif i >= n_nodes:
                yield SceneProblem("UNRESOLVED_REFERENCE", p, f"node {i} does not exist ({n_nodes} nodes)")
            elif not listing:
                continue
            elif i in seen:
                yield SceneProblem("DUPLICATE_ELEMENTS", p, f"node {i} is listed twice in the scene")
            else:
                seen.add(i)
                if has_parent is None:
                    has_parent = _children(nodes)
                if i in has_parent:
                    yield SceneProblem("SCENE_NON_ROOT_NODE", p, f"node {i} is not a root node (it has a parent)")
    if "scene" in raw:
        si, count = raw["scene"], len(scenes) if isinstance(scenes, list) else 0
        if not _is_int(si):
            yield SceneProblem("TYPE_MISMATCH", "/scene", f"expected a scene index (an integer), got {_show(si)}")
        elif si < 0:
            yield SceneProblem("INVALID_INDEX", "/scene", f"expected a scene index (an integer ≥ 0), got {si}")
        elif si >= count:
            yield SceneProblem("UNRESOLVED_REFERENCE", "/scene", f"scene {si} does not exist ({count} scenes)")


def _children(nodes) -> set[int]:
    """Every integer any node lists as a child (the validator's parent test, tolerant of types)."""
    lists = [n.get("children") for n in nodes if isinstance(n, dict)] if isinstance(nodes, list) else []
    return {c for c in chain.from_iterable(k for k in lists if isinstance(k, list)) if _is_int(c)}


#: The problems that leave a scene unreadable (a reference to nothing, a value of the wrong
#: type): every reader refuses them. A node listed twice, or listed though it has a parent,
#: still reads; only a conversion, which writes each listed node as a root, refuses those.
UNREADABLE = frozenset({"TYPE_MISMATCH", "INVALID_INDEX", "UNRESOLVED_REFERENCE"})


def default_roots(path, raw: dict, *, listing: bool = True) -> list[int] | None:
    """The root nodes of the document's default scene (``scene``, else the first of
    ``scenes``), or None when it has no scenes. Refuses the first :func:`scene_problems`
    (only the :data:`UNREADABLE` ones unless ``listing``) with an :class:`InputError` at
    its pointer."""
    for problem in scene_problems(raw, listing=listing):
        raise InputError(path, problem.pointer, problem.message)
    scenes = raw.get("scenes") or []
    if not scenes:
        return None
    return list(scenes[raw.get("scene", 0)].get("nodes", []))
