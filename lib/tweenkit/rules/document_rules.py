"""Document rules (glTF only): the Khronos validator's animation codes, where it has one,
and tweenkit's own beyond them. They read the raw JSON and the decoded accessors."""
from __future__ import annotations

import numpy as np

from tweenkit.io.gltf.accessors import OUTPUT_FORMATS
from tweenkit.io.gltf.scenes import scene_problems
from tweenkit.model.arrays import sorted_unique
from tweenkit.rules.data import (
    as_objects,
    has_key,
    int_column,
    is_none,
    json_field,
    segment_any,
    take,
)
from tweenkit.rules.document_model import (
    PATH_CODE,
    ROTATION_CODE,
    WEIGHTS_CODE,
    ChannelInfo,
    DocumentContext,
)
from tweenkit.rules.framework import (
    GLTF_PATHS,
    TRS,
    UNIT_TOLERANCE,
    Rule,
    as_dict,
    as_index,
    as_list,
    at_text,
    fmt_g,
    format_of,
    key_time,
)

# ---------------------------------------------------------------------------------------------
# Document rules: the validator's animation codes


class DocumentRule(Rule):
    """A document rule. Its ``check`` screens the context's columns with numpy for the
    samplers or channels that may give a finding (a superset: a screen may pass too
    many, never too few) and runs its per-item test and message on those only."""

    scope = "document"
    validator = True


def _missing(ctx: DocumentContext, refs: np.ndarray) -> np.ndarray:
    """Per reference: an index (``refs >= 0``) to no accessor object."""
    return (refs >= 0) & ~take(ctx.acc.exists, refs, False)


class UnresolvedReference(DocumentRule):
    code = "UNRESOLVED_REFERENCE"
    description = ("a channel's sampler or target node, a sampler's input or output accessor, "
                   "the default `scene` or a node a scene lists does not exist")

    def check(self, ctx: DocumentContext):
        yield from _scene_findings(self, ctx)
        for s in ctx.sampler_items(_missing(ctx, ctx.s_input) | _missing(ctx, ctx.s_output)):
            for key in ("input", "output"):
                ref = getattr(s, key)
                if as_index(ref) is not None and ctx.accessor(ref) is None:
                    p = f"{s.where}/{key}"
                    yield self.finding(ctx.message(p, ctx.sampler_subject(s),
                                                   f"{key} accessor {ref} does not exist ({len(ctx.accessors)} accessors)"),
                                       pointer=p, **ctx.swhere(s))
        dangling = ((ctx.c_sampler_ref >= 0) & (ctx.c_sampler < 0)) | ((ctx.c_node_ref >= 0) & (ctx.c_node < 0))
        for c in ctx.channel_items(dangling):
            if as_index(c.sampler_ref) is not None and c.sampler is None:
                p = f"{c.where}/sampler"
                yield self.finding(ctx.message(p, ctx.subject(c), f"sampler {c.sampler_ref} does not exist "
                                               f"({c.anim.n_samplers} samplers)"), pointer=p, **ctx.where(c))
            if as_index(c.node_ref) is not None and c.node is None:
                yield self.finding(ctx.message(c.node_where, ctx.subject(c),
                                               f"target node {c.node_ref} does not exist ({len(ctx.nodes)} nodes)"),
                                   pointer=c.node_where, **ctx.where(c))


def _scene_findings(rule: DocumentRule, ctx: DocumentContext):
    """``rule``'s findings among the scene problems (:func:`tweenkit.io.gltf.scenes.scene_problems`,
    listed once per context): the same codes, pointers and messages the reader refuses with."""
    problems = ctx._screens.get("scenes")
    if problems is None:
        problems = ctx._screens["scenes"] = list(scene_problems(ctx.raw))
    for p in problems:
        if p.code == rule.code:
            yield rule.finding(f"{ctx.file}: {p.pointer}: {p.message}", pointer=p.pointer)


class _SceneRule(DocumentRule):
    """A rule whose findings are the scene problems of its code."""

    def check(self, ctx):
        return _scene_findings(self, ctx)


class SceneTypeMismatch(_SceneRule):
    code = "TYPE_MISMATCH"
    description = "`scene`, `scenes` or a scene's `nodes` is not of its type (an integer, an array of objects, an array)"


class SceneInvalidIndex(_SceneRule):
    code = "INVALID_INDEX"
    description = "`scene` or an entry of a scene's `nodes` is not an integer ≥ 0"


class SceneDuplicateNode(_SceneRule):
    code = "DUPLICATE_ELEMENTS"
    description = "a scene lists one node twice"


class SceneNonRootNode(_SceneRule):
    code = "SCENE_NON_ROOT_NODE"
    description = "a scene lists a node that has a parent"


class DuplicateTargets(DocumentRule):
    code = "ANIMATION_DUPLICATE_TARGETS"
    description = "two channels of one animation target the same node property"

    def check(self, ctx):
        # Other KHR_animation_pointer targets (no node property) are not compared: the validator
        # does not compare them either.
        targeted = np.flatnonzero((ctx.c_node >= 0) & (ctx.c_path >= 0))
        key = (ctx.c_anim[targeted] * (len(ctx.nodes) + 1) + ctx.c_node[targeted]) * len(GLTF_PATHS) \
            + ctx.c_path[targeted]
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        later = np.flatnonzero(first[inverse] != np.arange(len(key)))  # not the first with its target
        for j in later.tolist():
            o, c = ctx.channel_at(int(targeted[first[inverse[j]]])), ctx.channel_at(int(targeted[j]))
            p = f"{o.where}/target"
            yield self.finding(ctx.message(p, ctx.subject(o), f"same target as channel {c.index}; "
                                           "players apply only one of them"), pointer=p, **ctx.where(o))


def _node_flags(ctx: DocumentContext, flag: str) -> np.ndarray:
    """Per channel: its target node exists and has ``flag`` (:func:`_node_columns`)."""
    flags = ctx.screen("nodes", lambda: _node_columns(ctx))[flag]
    return (ctx.c_node >= 0) & flags[np.maximum(ctx.c_node, 0)] if len(flags) else np.zeros(len(ctx.c_node), bool)


def _node_columns(ctx: DocumentContext) -> dict:
    """Per node (a non-object reads as ``{}``): ``matrix`` (it has a ``matrix`` key) and
    ``skinned`` (``skin`` and ``mesh`` both set, not null)."""
    nodes = as_objects(ctx.nodes)[0]
    return {"matrix": has_key(nodes, "matrix"),
            "skinned": ~is_none(json_field(nodes, "skin")) & ~is_none(json_field(nodes, "mesh"))}


_TRS_CODES = [PATH_CODE[p] for p in TRS]


class BufferViewTooLong(DocumentRule):
    code = "BUFFER_VIEW_TOO_LONG"
    description = "a bufferView runs past the byteLength of its buffer (its data would be cut or invented)"

    def check(self, ctx):
        buffers = as_list(ctx.raw.get("buffers"))
        if not ctx.views or not buffers:
            return
        # The view columns the accessor screen reads (int_column: -1 for what is not an int),
        # read as this rule's values: a non-negative int below 2^62, else byteLength -1
        # (no length: never too short), byteOffset 0, view byteLength 0.
        blen = int_column(json_field(as_objects(buffers)[0], "byteLength"))
        blen[blen < 0] = -1
        a = ctx.acc
        vb, off, vlen = a.view_buffer, np.maximum(a.view_offset, 0), np.maximum(a.view_length, 0)
        known = (vb >= 0) & (vb < len(blen))
        cap = np.where(known, blen[np.clip(vb, 0, len(blen) - 1)], -1)
        for i in np.flatnonzero(known & (cap >= 0) & (off + vlen > cap)).tolist():
            p = f"/bufferViews/{i}/byteLength"
            yield self.finding(f"{ctx.file}: {p}: bufferView {i} (bytes {off[i]} to {off[i] + vlen[i]}) does not fit "
                               f"buffer {vb[i]} (byteLength {cap[i]})", pointer=p)


class TargetNodeMatrix(DocumentRule):
    code = "ANIMATION_CHANNEL_TARGET_NODE_MATRIX"
    description = "a channel animates translation, rotation or scale of a node defined by a matrix"

    def check(self, ctx):
        for c in ctx.channel_items(np.isin(ctx.c_path, _TRS_CODES) & _node_flags(ctx, "matrix")):
            if c.node is not None and c.path in TRS and "matrix" in as_dict(ctx.nodes[c.node]):
                p = f"{c.where}/target"
                yield self.finding(ctx.message(p, ctx.subject(c), f"node {c.node} has a matrix; TRS channels "
                                               "cannot animate it"), pointer=p, **ctx.where(c))


class WeightsNoMorphs(DocumentRule):
    code = "ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS"
    description = "a weights channel targets a node whose mesh has no morph targets"

    def check(self, ctx):
        for c in ctx.channel_items((ctx.c_node >= 0) & (ctx.c_path == WEIGHTS_CODE)):
            if c.node is not None and c.path == "weights" and not ctx.morph_targets(c.node):
                p = f"{c.where}/target"
                why = "has no mesh" if ctx.morph_targets(c.node) is None else "has a mesh without morph targets"
                yield self.finding(ctx.message(p, ctx.subject(c), f"node {c.node} {why}"), pointer=p, **ctx.where(c))


class TargetNodeSkin(DocumentRule):
    code = "ANIMATION_CHANNEL_TARGET_NODE_SKIN"
    severity = "warning"
    description = "translation, rotation or scale animated on a skinned mesh node has no effect"

    def check(self, ctx):
        skinned = _node_flags(ctx, "skinned")
        for c in ctx.channel_items(np.isin(ctx.c_path, _TRS_CODES) & skinned):
            node = as_dict(ctx.nodes[c.node]) if c.node is not None else {}
            if c.path in TRS and node.get("skin") is not None and node.get("mesh") is not None and not c.pointer:
                p = f"{c.where}/target/path"
                yield self.finding(ctx.message(p, ctx.subject(c), f"node {c.node} is a skinned mesh; its own "
                                               "transform does not move it (animate its joints)"), pointer=p,
                                   **ctx.where(c))


class SamplerAccessorWithByteStride(DocumentRule):
    code = "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE"
    description = "an animation sampler accessor's bufferView defines byteStride"

    def check(self, ctx):
        strided = ctx.acc.strided_view
        for s in ctx.sampler_items(take(strided, ctx.s_input, False) | take(strided, ctx.s_output, False)):
            for key in ("input", "output"):
                acc = ctx.accessor(getattr(s, key))
                v = as_index(as_dict(acc).get("bufferView"))
                if v is not None and v < len(ctx.views) and as_dict(ctx.views[v]).get("byteStride") is not None:
                    p = f"{s.where}/{key}"
                    yield self.finding(ctx.message(p, ctx.sampler_subject(s),
                                                   f"{key} accessor {getattr(s, key)} uses bufferView {v}, which has "
                                                   f"byteStride {ctx.views[v].get('byteStride')!r}"),
                                       pointer=p, **ctx.swhere(s))



class InputInvalidFormat(DocumentRule):
    code = "ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT"
    description = "an animation input accessor is not SCALAR FLOAT"

    def check(self, ctx):
        a = ctx.acc
        for s in ctx.sampler_items(take(a.exists & ~a.scalar_float, ctx.s_input, False)):
            acc = ctx.accessor(s.input)
            if acc is None:
                continue
            if acc.get("type") != "SCALAR" or acc.get("componentType") != 5126 or acc.get("normalized"):
                ctx.explain(s.input)
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s),
                                               f"input accessor {s.input} is {format_of(acc)}; expected SCALAR FLOAT"),
                                   pointer=p, **ctx.swhere(s))


class InputWithoutBounds(DocumentRule):
    code = "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS"
    description = "animation input accessors must define min and max"

    def check(self, ctx):
        a = ctx.acc
        for s in ctx.sampler_items(take(a.exists & ~a.bounds, ctx.s_input, False)):
            acc = ctx.accessor(s.input)
            if acc is not None and ("min" not in acc or "max" not in acc):
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"input accessor {s.input} has no "
                                               f"{'min/max' if 'min' not in acc and 'max' not in acc else ('min' if 'min' not in acc else 'max')}"),
                                   pointer=p, **ctx.swhere(s))


class InputTooFewElements(DocumentRule):
    code = "ANIMATION_SAMPLER_INPUT_ACCESSOR_TOO_FEW_ELEMENTS"
    description = "a CUBICSPLINE sampler has fewer than 2 keys"

    def check(self, ctx):
        # count -1 in the column: not a non-negative int (the test below reads the JSON itself)
        for s in ctx.sampler_items(ctx.s_cubic & (take(ctx.acc.count, ctx.s_input, 2) < 2)):
            n = ctx.count(s.input)
            if s.interpolation == "CUBICSPLINE" and n is not None and n < 2:
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"CUBICSPLINE needs at least 2 keys, "
                                               f"input accessor {s.input} has {n}"), pointer=p, **ctx.swhere(s))


def _output_spec(ctx: DocumentContext, c: ChannelInfo):
    """(accessor type, allowed formats) for a channel's output, or None when unknown."""

    return OUTPUT_FORMATS.get(c.path) if c.path in OUTPUT_FORMATS else None


def _channel_output(ctx: DocumentContext) -> np.ndarray:
    """Per channel: its sampler's output accessor reference (-1: no sampler or not an index)."""
    return take(ctx.s_output, ctx.c_sampler, -1)


def _channel_input(ctx: DocumentContext) -> np.ndarray:
    return take(ctx.s_input, ctx.c_sampler, -1)


class OutputInvalidFormat(DocumentRule):
    code = "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT"
    description = "an animation output accessor's type or component type does not fit the target path"

    def check(self, ctx):
        out = _channel_output(ctx)
        fits = np.zeros(len(out), dtype=bool)
        for path, code in PATH_CODE.items():
            on = ctx.c_path == code
            if on.any():
                fits[on] = take(ctx.acc.output_ok(path), out[on], False)
        seen = set()
        for c in ctx.channel_items((ctx.c_path >= 0) & ~fits & ~_missing(ctx, out) & (out >= 0)):
            spec = _output_spec(ctx, c)
            acc = ctx.accessor(c.sampler.output) if c.sampler is not None else None
            if spec is None or acc is None:
                continue
            want, formats = spec
            ct, norm = acc.get("componentType"), bool(acc.get("normalized", False))
            ok = acc.get("type") == want and isinstance(ct, int) and not isinstance(ct, bool) and (ct, norm) in formats
            if not ok and (c.sampler.output, c.path) not in seen:
                seen.add((c.sampler.output, c.path))
                ctx.explain(c.sampler.output)
                p = f"{c.where}/sampler"
                yield self.finding(ctx.message(p, ctx.subject(c), f"output accessor {c.sampler.output} is "
                                               f"{format_of(acc)}, not a valid {c.path} output ({want} FLOAT"
                                               f"{' or normalized integers' if len(formats) > 1 else ''})"),
                                   pointer=p, **ctx.where(c))


#: Counts at or above this go to the exact test (no int64 overflow in ``keys * 3``).
_COUNT_SCREEN_LIMIT = 1 << 40


class OutputInvalidCount(DocumentRule):
    code = "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT"
    description = "an animation output accessor's count does not match its input (× 3 for CUBICSPLINE, × morph targets)"

    def check(self, ctx):
        keys = take(ctx.acc.count, _channel_input(ctx), -1)
        have = take(ctx.acc.count, _channel_output(ctx), -1)
        per_key = np.where(take(ctx.s_cubic, ctx.c_sampler, False), 3, 1)
        odd = (keys >= _COUNT_SCREEN_LIMIT) | (have >= _COUNT_SCREEN_LIMIT) | (ctx.c_path == WEIGHTS_CODE)
        maybe = (ctx.c_sampler >= 0) & (ctx.c_path >= 0) & (ctx.c_node >= 0) & take(ctx.s_known, ctx.c_sampler, False)
        for c in ctx.channel_items(maybe & (odd | (have != keys * per_key))):
            s = c.sampler
            if s is None or c.path is None or c.node is None or s.interp is None:
                continue
            keys, have = ctx.count(s.input), ctx.count(s.output)
            if keys is None or have is None or keys < 1 or have < 1 or ctx.accessor(s.output) is None:
                continue  # an empty accessor is TWEENKIT_SAMPLER_ACCESSOR_EMPTY's (the validator skips it too)
            width = 1
            if c.path == "weights":
                width = ctx.morph_targets(c.node)
                if not width:
                    continue
            want = keys * s.per_key * width
            if have != want:
                p = f"{c.where}/sampler"
                detail = f"{keys} {s.interpolation} key(s)" + (" × 3" if s.per_key == 3 else "") + \
                    (f" × {width} morph targets" if c.path == "weights" else "")
                yield self.finding(ctx.message(p, ctx.subject(c), f"output accessor {s.output} has {have} "
                                               f"element(s); {detail} need {want}"), pointer=p, **ctx.where(c))


# Data rules. Fast accessors (tightly packed FLOAT, see rule_data.AccessorColumns) are screened
# together from their stored floats; the per-accessor test below runs on the rest and on the
# fast ones a screen flags. The screens are computed once per file (ctx.screen).


def _first_uses(refs: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(positions, references) of the first occurrence of each valid reference, in order."""
    pos = np.flatnonzero(valid)
    _, first = np.unique(refs[pos], return_index=True)
    pos = np.sort(pos[first])
    return pos, refs[pos]


def _read_by_the_reader(idx: np.ndarray, known: dict) -> np.ndarray:
    """Which accessors of ``idx`` the reader has measured (keys of ``known``)."""
    return np.fromiter(map(known.__contains__, idx.tolist()), dtype=bool, count=len(idx))


def _input_screen(ctx: DocumentContext) -> dict:
    """Per accessor: fast SCALAR data with a negative time / a step that does not increase
    (the same float32 comparisons the rules make) / only finite times.

    Inputs the reader has checked (``checked_times``: finite, strictly increasing, the
    stored floats widened exactly to float64) need no second pass: their first time says
    whether any is negative."""
    a = ctx.acc
    idx = sorted_unique(ctx.s_input[(ctx.s_input >= 0) & (ctx.s_input < a.n)])
    idx = idx[a.fast[idx] & (a.width[idx] == 1)]
    negative = np.zeros(a.n, dtype=bool)
    stalls = np.zeros(a.n, dtype=bool)
    finite = np.zeros(a.n, dtype=bool)
    known = getattr(ctx.doc, "checked_times", None)
    if known:
        have = _read_by_the_reader(idx, known)
        negative[idx[have]] = np.fromiter((known[i][0] < 0 for i in idx[have].tolist()), dtype=bool,
                                          count=int(have.sum()))
        finite[idx[have]] = True
        idx = idx[~have]
    t, off = a.floats(idx)
    if len(idx):
        negative[idx] = segment_any(t < 0, off)
        steps = np.concatenate([[False], t[1:] <= t[:-1]])
        steps[off[:-1]] = False  # from one accessor into the next: not a step
        stalls[idx] = segment_any(steps, off)
        finite[idx] = ~segment_any(~np.isfinite(t), off)
    return {"clear": a.fast & (a.width == 1), "negative": negative, "stalls": stalls, "finite": finite}


def _input_data(ctx: DocumentContext, flagged: str):
    """(sampler, times) once per input accessor that holds data (first sampler using it),
    for the accessors the input screen does not clear of ``flagged``."""
    a = ctx.acc
    scr = ctx.screen("inputs", lambda: _input_screen(ctx))
    has = take(a.has_data, ctx.s_input, False)
    pos, refs = _first_uses(ctx.s_input, has)
    keep = ~scr["clear"][refs] | scr[flagged][refs]
    for g in pos[keep].tolist():
        s = ctx.sampler_at(g)
        t = ctx.times(s)
        if t is not None:
            yield s, t


class InputNegative(DocumentRule):
    code = "ACCESSOR_ANIMATION_INPUT_NEGATIVE"
    description = "animation key times must not be negative"

    def check(self, ctx):
        for s, t in _input_data(ctx, "negative"):
            bad = np.flatnonzero(t < 0)
            if len(bad):
                k = int(bad[0])
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"key {k} at {fmt_g(t[k])} s is negative"
                                               + (f" ({len(bad)} negative keys)" if len(bad) > 1 else "")),
                                   pointer=p, **ctx.swhere(s, time=float(t[k]), key=k))


class InputNonIncreasing(DocumentRule):
    code = "ACCESSOR_ANIMATION_INPUT_NON_INCREASING"
    description = "animation key times must increase strictly"

    def check(self, ctx):
        for s, t in _input_data(ctx, "stalls"):
            bad = np.flatnonzero(t[1:] <= t[:-1]) + 1
            if len(bad):
                k = int(bad[0])
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"key {k} at {fmt_g(t[k])} s is not after "
                                               f"key {k - 1} at {fmt_g(t[k - 1])} s"
                                               + (f" ({len(bad)} such keys)" if len(bad) > 1 else "")),
                                   pointer=p, **ctx.swhere(s, time=float(t[k]), key=k))


def _finite_screen(ctx: DocumentContext) -> np.ndarray:
    """Per accessor: fast, and every stored float finite. The input screen has read the
    times, and rotations the unit screen clears are finite (their squared norms are in
    range); the rest are read from the buffers."""
    a = ctx.acc
    clear = ctx.screen("unit", lambda: _unit_screen(ctx)) | ctx.screen("inputs", lambda: _input_screen(ctx))["finite"]
    refs = np.concatenate([ctx.s_input, ctx.s_output])
    idx = sorted_unique(refs[(refs >= 0) & (refs < a.n)])
    rest = idx[a.fast[idx] & ~clear[idx]]
    clear[rest] = ~a.nonfinite(rest)
    return clear


class InvalidFloat(DocumentRule):
    code = "ACCESSOR_INVALID_FLOAT"
    description = "an animation accessor holds NaN or infinite values"

    def check(self, ctx):
        clear = ctx.screen("finite", lambda: _finite_screen(ctx))
        # Sampler references in rule order (input, output of sampler 0, then of sampler 1, ...),
        # each accessor at its first use; the screen clears the fast, finite ones.
        refs = np.stack([ctx.s_input, ctx.s_output], axis=1).reshape(-1)
        pos, refs = _first_uses(refs, refs >= 0)
        for p_ in pos[~take(clear, refs, False)].tolist():
            s, key = ctx.sampler_at(p_ // 2), ("input", "output")[p_ % 2]
            i = as_index(getattr(s, key))
            a = ctx.data(i)
            if a is None:
                continue
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
            if len(bad):
                e = int(bad[0])
                t = ctx.times(s)
                k = e if key == "input" else (e // (len(a) // len(t)) if t is not None and len(t)
                                              and len(a) % len(t) == 0 else None)
                p = f"{s.where}/{key}"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"{key} accessor {i} element {e} "
                                               + (f"(key {k}{at_text(t, k)}) " if k is not None else "")
                                               + f"is {a[e].tolist()}"
                                               + (f"; {len(bad)} such elements" if len(bad) > 1 else "")),
                                   pointer=p, **ctx.swhere(s, time=key_time(t, k) if k is not None else None,
                                                           key=k))


#: The unit screen flags keys within this of the tolerance (float32 norms are good to ~1e-7).
_UNIT_SCREEN_MARGIN = 1e-4


def _unit_screen(ctx: DocumentContext) -> np.ndarray:
    """Per accessor: fast VEC4 data whose every row is a unit quaternion well inside the
    tolerance (so no key set of it, values or CUBICSPLINE triplets, can be non-unit).

    The reader has measured the outputs of its LINEAR and STEP rotation channels
    (``unit_error``: the largest |‖q‖ − 1| of the stored rows, float32 norms like the
    exact test's); the same bounds clear those without reading them again."""
    a = ctx.acc
    out = _channel_output(ctx)[ctx.c_path == ROTATION_CODE]
    idx = sorted_unique(out[(out >= 0) & (out < a.n)])
    idx = idx[a.fast[idx] & (a.width[idx] == 4)]
    clear = np.zeros(a.n, dtype=bool)
    known = getattr(ctx.doc, "unit_error", None)
    if known:  # measured by the reader: every stored row within the screen's bounds
        have = _read_by_the_reader(idx, known)
        err = np.fromiter(map(known.__getitem__, idx[have].tolist()), dtype=np.float64, count=int(have.sum()))
        clear[idx[have]] = err <= UNIT_TOLERANCE - _UNIT_SCREEN_MARGIN   # NaN: False
        idx = idx[~have]
    lo, hi = (1 - UNIT_TOLERANCE + _UNIT_SCREEN_MARGIN) ** 2, (1 + UNIT_TOLERANCE - _UNIT_SCREEN_MARGIN) ** 2
    for group, v, off in a.chunks(idx):
        # squared norms in float32 (error ~1e-7, far inside the margin); no sqrt needed
        with np.errstate(over="ignore", invalid="ignore"):  # huge or inf keys: the exact test's
            sq = v * v
            n2 = (sq[0::4] + sq[1::4]) + (sq[2::4] + sq[3::4])
        if n2.min() >= lo and n2.max() <= hi:  # the usual case; NaN fails both tests
            clear[group] = True
        else:
            clear[group] = ~segment_any(~((n2 >= lo) & (n2 <= hi)), off // 4)  # NaN, inf: the exact test
    return clear


class NonUnitQuaternion(DocumentRule):
    code = "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"
    description = f"rotation keys must be unit quaternions (|‖q‖ - 1| ≤ {UNIT_TOLERANCE}; CUBICSPLINE: the values)"

    def check(self, ctx):
        clear = ctx.screen("unit", lambda: _unit_screen(ctx))
        seen = set()
        for c in ctx.channel_items((ctx.c_path == ROTATION_CODE) & ~take(clear, _channel_output(ctx), False)):
            s = c.sampler
            if c.path != "rotation" or s is None or s.interp is None or (as_index(s.output), s.per_key) in seen:
                continue
            out = ctx.data(s.output)
            if out is None or out.shape[1] != 4:
                continue
            seen.add((as_index(s.output), s.per_key))
            if s.per_key == 3:
                if len(out) % 3:
                    continue
                out = out[1::3]
            with np.errstate(invalid="ignore"):
                n = np.sqrt(np.einsum("ij,ij->i", out, out))
                dev = np.abs(n - 1.0)
            bad = np.flatnonzero(dev > UNIT_TOLERANCE)  # NaN compares False: ACCESSOR_INVALID_FLOAT's job
            if not len(bad):
                continue
            k = int(bad[0])
            t = ctx.times(s)
            worst = int(bad[np.argmax(dev[bad])])
            zero = int(np.sum(n[bad] < 1e-12))
            p = f"{c.where}/sampler"
            what = "zero-length" if n[k] < 1e-12 else f"length {n[k]:.6g}"
            yield self.finding(ctx.message(p, ctx.subject(c), f"key {k}{at_text(t, k)} is {what} (tolerance "
                                           f"{UNIT_TOLERANCE}); {len(bad)} of {len(n)} key(s) non-unit, worst key "
                                           f"{worst} length {n[worst]:.6g}" + (f", {zero} zero-length" if zero else "")),
                               pointer=p, **ctx.where(c, time=key_time(t, k), key=k))


# Document rules beyond the validator


class SamplerAccessorWithoutData(DocumentRule):
    code = "TWEENKIT_SAMPLER_ACCESSOR_WITHOUT_DATA"
    validator = False
    description = ("an animation accessor without bufferView or sparse reads as zeros: key times all 0, "
                   "or zero-length rotations")

    def check(self, ctx):
        a = ctx.acc
        empty = a.exists & ~a.has_data
        seen = set()
        for s in ctx.sampler_items(take(empty, ctx.s_input, False)):
            i = as_index(s.input)
            n = ctx.count(i)
            if ctx.accessor(i) is not None and not ctx.has_data(i) and n is not None and n >= 2 and i not in seen:
                seen.add(i)
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"input accessor {i} has no bufferView: "
                                               f"its {n} key times are all 0"), pointer=p, **ctx.swhere(s, key=1, time=0.0))
        for c in ctx.channel_items((ctx.c_path == ROTATION_CODE) & take(empty, _channel_output(ctx), False)):
            s = c.sampler
            if c.path == "rotation" and s is not None and ctx.accessor(s.output) is not None \
                    and not ctx.has_data(s.output) and (c.where, s.output) not in seen:
                seen.add((c.where, s.output))
                p = f"{c.where}/sampler"
                yield self.finding(ctx.message(p, ctx.subject(c), f"output accessor {s.output} has no bufferView: "
                                               "every rotation key is a zero-length quaternion"),
                                   pointer=p, **ctx.where(c, key=0))


class UnknownInterpolation(DocumentRule):
    code = "TWEENKIT_SAMPLER_INTERPOLATION_UNKNOWN"
    validator = False
    description = "a sampler's interpolation is not STEP, LINEAR or CUBICSPLINE"

    def check(self, ctx):
        for s in ctx.sampler_items(~ctx.s_known):
            if s.interp is None:
                p = f"{s.where}/interpolation"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"interpolation {s.interpolation!r} is "
                                               "not STEP, LINEAR or CUBICSPLINE"), pointer=p, **ctx.swhere(s))


class SamplerAccessorEmpty(DocumentRule):
    code = "TWEENKIT_SAMPLER_ACCESSOR_EMPTY"
    validator = False
    description = "a sampler's input or output accessor has count 0 (or no valid count): the sampler has no keys"

    def check(self, ctx):
        a = ctx.acc
        keyless = a.exists & (a.count < 1)  # count -1: not a non-negative int
        for s in ctx.sampler_items(take(keyless, ctx.s_input, False) | take(keyless, ctx.s_output, False)):
            for key in ("input", "output"):
                i = getattr(s, key)
                acc = ctx.accessor(i)
                if acc is None:
                    continue
                n = acc.get("count")
                if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
                    ctx.explain(i)
                    if key == "input":
                        ctx.explain(s.output)  # an output without keys is moot
                    p = f"{s.where}/{key}"
                    yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"{key} accessor {i} has count "
                                                   f"{n!r}: no keys"), pointer=p, **ctx.swhere(s))
