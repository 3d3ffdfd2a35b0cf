"""Hostile hierarchies and scene references (issue #25): long chains, a million nodes, scenes
that name what does not exist, and JSON whose keys or GLB chunks come twice.

Every file is built as text (a 1,000,000-node chain is 22 MB and takes well under a second)."""
from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

from hostile.cases import Case

#: One rotation sampler: 2 keys over 1 s, a quarter turn about Y.
_TIMES = np.array([0.0, 1.0], np.float32)
_ROT = np.array([[0, 0, 0, 1], [0, 0.7071068, 0, 0.7071068]], np.float32)
_BLOB = _TIMES.tobytes() + _ROT.tobytes()


def doc_text(nodes_json: str, animated, scene: str = '"scene":0,"scenes":[{"nodes":[0]}]') -> str:
    """A glTF whose ``nodes`` array is ``nodes_json`` (text), rotation channels on ``animated``."""
    channels = ",".join(f'{{"sampler":0,"target":{{"node":{a},"path":"rotation"}}}}' for a in animated)
    uri = "data:application/octet-stream;base64," + base64.b64encode(_BLOB).decode()
    return ('{"asset":{"version":"2.0"},' + (scene + "," if scene else "") + f'"nodes":{nodes_json},'
            f'"buffers":[{{"byteLength":{len(_BLOB)},"uri":"{uri}"}}],'
            '"bufferViews":[{"buffer":0,"byteLength":8},{"buffer":0,"byteOffset":8,"byteLength":32}],'
            '"accessors":[{"bufferView":0,"componentType":5126,"count":2,"type":"SCALAR","min":[0],"max":[1]},'
            '{"bufferView":1,"componentType":5126,"count":2,"type":"VEC4"}],'
            f'"animations":[{{"samplers":[{{"input":0,"output":1}}],"channels":[{channels}]}}]}}')


def chain(n: int) -> str:
    """``nodes`` of an ``n``-node chain: node i's only child is i + 1."""
    return "[" + ",".join(f'{{"children":[{i + 1}]}}' for i in range(n - 1)) + ",{}]"


def write_chain(folder: Path, n: int, animated, name: str = "chain.gltf") -> Path:
    path = folder / name
    path.write_text(doc_text(chain(n), animated))
    return path


def _chain_case(n: int, animated, *args):
    """A build: an ``n``-node chain as ``chain.gltf``, then ``args`` ({} is the file)."""
    def build(folder):
        f = write_chain(folder, n, animated).name
        return [a.format(f) for a in args]
    return build


def _unchanged(name: str):
    def check(folder, proc):
        assert not (folder / name).exists(), "a refused command wrote its output"
    return check


def _small(scene: str, name: str = "s.gltf"):
    """Two nodes (1 under 0), node 1 animated, with ``scene`` as the scene text."""
    def build(folder):
        (folder / name).write_text(doc_text('[{"children":[1]},{}]', [1], scene))
        return name
    return build


def _reports(code: str):
    def check(folder, proc):
        assert code in proc.stdout.decode(), proc.stdout.decode()[-2000:]
    return check


#: The scene references the issue names, and the validator's code and pointer for each.
SCENE_VARIANTS = [
    ("scene7", '"scene":7,"scenes":[{"nodes":[0]}]', "UNRESOLVED_REFERENCE", "/scene"),
    ("scenenode44", '"scene":0,"scenes":[{"nodes":[0,44]}]', "UNRESOLVED_REFERENCE", "/scenes/0/nodes/1"),
    ("scenenodesx", '"scene":0,"scenes":[{"nodes":"x"}]', "TYPE_MISMATCH", "/scenes/0/nodes"),
]


def _scene_cases() -> list[Case]:
    out = []
    for name, scene, code, pointer in SCENE_VARIANTS:
        build = _small(scene)
        out.append(Case(f"{name}_check", lambda f, b=build: ["check", b(f)], 1, check=_reports(code)))
        out.append(Case(f"{name}_convert", lambda f, b=build: ["convert", b(f), "out.usda"], 2,
                        check=_unchanged("out.usda"), says=f"s.gltf: {pointer}: "))
        out.append(Case(f"{name}_resample", lambda f, b=build: ["resample", b(f), "-o", "out.gltf"], 2,
                        check=_unchanged("out.gltf"), says=f"s.gltf: {pointer}: "))
    # Read, but a spec error with no single right repair: check reports it, operations refuse it.
    build = _small('"scene":0,"scenes":[{"nodes":[0,1]}]')
    out.append(Case("scene_nonroot_check", lambda f: ["check", build(f)], 1, check=_reports("SCENE_NON_ROOT_NODE")))
    out.append(Case("scene_nonroot_convert", lambda f: ["convert", build(f), "out.usda"], 2,
                    check=_unchanged("out.usda"), says="s.gltf: /scenes/0/nodes/1: SCENE_NON_ROOT_NODE: node 1 is not a root node"))
    return out


def _duplicate_animations(folder):
    text = doc_text('[{"children":[1]},{}]', [1])
    (folder / "d.gltf").write_text(text[:-1] + ',"animations":[]}')
    return ["resample", "d.gltf", "-o", "out.gltf"]


def _duplicate_nested(folder):
    text = doc_text('[{"children":[1]},{}]', [1]).replace('"path":"rotation"', '"path":"rotation","path":"scale"')
    (folder / "d.gltf").write_text(text)
    return ["check", "d.gltf"]


def _two_json_chunks(folder):
    doc = json.loads(doc_text('[{"children":[1]},{}]', [1]))
    chunks = b""
    for d in (doc, {**doc, "animations": []}):
        js = json.dumps(d).encode()
        js += b" " * (-len(js) % 4)
        chunks += struct.pack("<II", len(js), 0x4E4F534A) + js
    (folder / "two.glb").write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks)
    return ["convert", "two.glb", "out.usda"]


def _million(folder):
    write_chain(folder, 1_000_000, [0, 999_999])
    return folder


CASES = [
    # 100,000-node chain, three animated nodes: a legal file, done in bounded memory and time.
    Case("chain100k_check", _chain_case(100_000, [0, 50_000, 99_999], "check", "{}"), 0, timeout=60),
    Case("chain100k_compare", _chain_case(100_000, [0, 50_000, 99_999], "compare", "{}", "{}"), 0, timeout=60),
    # 5,000 deep: every walk is iterative; measured fine, but its USD paths (depth²) are refused.
    Case("chain5k_compare", _chain_case(5_000, [0, 4_999], "compare", "{}", "{}"), 0, timeout=60),
    Case("chain5k_convert", _chain_case(5_000, [0, 4_999], "convert", "{}", "out.usda"), 2, timeout=60,
         check=_unchanged("out.usda"), says="out of proportion to the file"),
    # A million nodes: counted before one is built, refused in one line.
    Case("nodes1m_compare", lambda f: ["compare", _million(f) / "chain.gltf", "chain.gltf"], 2, timeout=60,
         says="chain.gltf: /nodes: 1,000,000 nodes"),
    Case("nodes1m_convert", lambda f: ["convert", _million(f) / "chain.gltf", "out.usda"], 2, timeout=60,
         check=_unchanged("out.usda"), says="chain.gltf: /nodes: 1,000,000 nodes"),
    *_scene_cases(),
    Case("duplicate_key_animations", _duplicate_animations, 2, check=_unchanged("out.gltf"),
         says="d.gltf: /animations: the key 'animations' appears twice"),
    Case("duplicate_key_nested_check", _duplicate_nested, 2,
         says="d.gltf: /animations/0/channels/0/target/path: the key 'path' appears twice"),
    Case("glb_two_json_chunks", _two_json_chunks, 2, check=_unchanged("out.usda"),
         says="GLB has a second JSON chunk"),
]
