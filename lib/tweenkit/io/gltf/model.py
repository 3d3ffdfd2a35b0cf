"""The pygltflib boundary: glTF JSON <-> pygltflib's ``GLTF2`` objects, both ways, fast.

pygltflib's ``GLTF2`` is the interchange type of the Python API
(:func:`tweenkit.io.from_gltf2`, :func:`tweenkit.io.as_gltf2`). Its own
conversions are slow: ``GLTF2.from_dict``/``from_json`` send every object
through dataclasses_json (about a millisecond per accessor: 18.8 s for a
15,000-accessor file), and so does ``GLTF2.to_dict`` (8.4 s for 9,000
accessors); ``GLTF2.to_json`` is 1.8 s there. The dataclasses themselves are
cheap, so:

* :func:`build` walks the type hints once per class and calls the dataclass
  constructors directly: the objects ``GLTF2.from_json`` makes (``Attributes``
  for a primitive's ``attributes``, plain dicts for its morph ``targets``), without
  from_json's per-value round trip. Keys pygltflib does not declare (unknown
  properties) are set as plain attributes, so nothing read is lost.
* :func:`document_json` turns a ``GLTF2`` back into glTF JSON: exactly
  ``json.loads(gltf.to_json())`` (pygltflib's own ``delete_empty_keys`` rules:
  ``None``, empty lists, dicts and strings are left out), plus any undeclared
  attribute :func:`build` kept, in about a tenth of the time.

Not checked here: that the JSON is a valid glTF. Wrong types pass through for
the reader (:mod:`tweenkit.io.gltf.read`) to report with their JSON pointer.
"""
from __future__ import annotations

import dataclasses
import typing
from functools import lru_cache


@lru_cache(maxsize=None)
def _plan(cls) -> dict[str, tuple[str, type | None]]:
    """field -> ("one" | "list" | "attributes" | "plain", nested dataclass)."""
    from pygltflib import Attributes

    plan = {}
    for name, hint in typing.get_type_hints(cls).items():
        kind, inner = "plain", None
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        origin = typing.get_origin(hint)
        if hint is Attributes:
            kind = "attributes"
        elif dataclasses.is_dataclass(hint):
            kind, inner = "one", hint
        elif origin is typing.Union and len(args) == 1:
            sub = args[0]
            if dataclasses.is_dataclass(sub):
                kind, inner = "one", sub
            elif typing.get_origin(sub) in (list, typing.List) and typing.get_args(sub) and \
                    dataclasses.is_dataclass(typing.get_args(sub)[0]):
                kind, inner = "list", typing.get_args(sub)[0]
        elif origin in (list, typing.List) and args and dataclasses.is_dataclass(args[0]):
            kind, inner = "list", args[0]
        plan[name] = (kind, inner)
    return plan


def build(cls, data):
    """An instance of pygltflib dataclass ``cls`` from a JSON dict (recursively)."""
    if not isinstance(data, dict):
        return data  # leave wrong types for the reader's checks to report
    plan = _plan(cls)
    known, extra = {}, {}
    for key, value in data.items():
        spec = plan.get(key)
        if spec is None:
            extra[key] = value
            continue
        kind, inner = spec
        if kind == "one" and isinstance(value, dict):
            value = build(inner, value)
        elif kind == "list" and isinstance(value, list):
            value = [build(inner, v) for v in value]
        elif kind == "attributes" and isinstance(value, dict) and value:
            from pygltflib import Attributes

            value = Attributes(**value)  # as GLTF2.from_json does (an empty {} stays a dict there too)
        known[key] = value
    obj = cls(**known)
    for key, value in extra.items():
        try:
            setattr(obj, key, value)
        except (AttributeError, TypeError):
            pass
    return obj


def gltf_from_dict(doc: dict, blob: bytes | None = None):
    """A ``pygltflib.GLTF2`` of glTF JSON ``doc`` (and a GLB binary chunk ``blob``), as
    ``GLTF2.load_from_bytes`` would make it. ``doc`` is used, not copied."""
    from pygltflib import GLTF2

    gltf = build(GLTF2, doc)
    if blob is not None:
        gltf.set_binary_blob(blob)
    return gltf


_SCALARS = frozenset((str, int, float, bool, type(None)))


def _empty(v) -> bool:
    """pygltflib's ``delete_empty_keys`` test: ``None``, or an iterable of length 0."""
    return v is None or (hasattr(v, "__iter__") and len(v) == 0)


def _value(v, deleting: bool):
    """JSON of one value (``gltf_asdict``), with ``delete_empty_keys`` applied when ``deleting``."""
    t = type(v)
    if t in _SCALARS:
        return v
    if t is list or t is tuple:
        return [x if type(x) in _SCALARS else _value(x, deleting and _is_object(x)) for x in v]
    if t is dict:
        return _object(v.items(), deleting)
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return _object(((k, x) for k, x in vars(v).items() if k[:1] != "_"), deleting)
    if t.__name__ == "Attributes" and t.__module__ == "pygltflib":
        return _object(vars(v).items(), deleting)  # custom attributes start with "_": keep them
    if hasattr(v, "tolist"):  # numpy arrays and scalars put there by a caller
        return _value(v.tolist(), deleting)
    return v


def _is_object(v) -> bool:
    return type(v) is dict or type(v).__name__ == "Attributes" or \
        (dataclasses.is_dataclass(v) and not isinstance(v, type))


def _object(items, deleting: bool) -> dict:
    out = {}
    for k, x in items:
        if deleting and _empty(x):
            continue
        if type(x) in _SCALARS:
            out[k] = x
        else:  # delete_empty_keys recurses into objects except under "extensions", and into lists
            out[k] = _value(x, deleting and (k != "extensions" or not _is_object(x)))
    return out


def document_json(gltf) -> dict:
    """The glTF JSON of a ``pygltflib.GLTF2``: ``json.loads(gltf.to_json())``, computed
    directly (a fresh tree of dicts, lists and scalars; ``gltf`` is not changed),
    keeping undeclared attributes :func:`build` set. No validation."""
    return _value(gltf, True)
