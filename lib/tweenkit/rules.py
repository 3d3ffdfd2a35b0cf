"""Animation data rules: small classes with a code, a default severity and a description
(usdchecker style). ``check_scene`` runs them and returns findings as data.

Where the Khronos glTF-Validator has a code for the same condition, the rule
uses that exact code string. Hard spec violations that make a file unreadable
(non-increasing times, count mismatches, unresolved references, NaN) are
raised by the reader as :class:`~tweenkit.errors.InputError` instead.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .scene import Scene

SEVERITIES = ("error", "warning", "info")

#: The validator's tolerance on |‖q‖ - 1| for rotation outputs.
UNIT_TOLERANCE = 0.00769


@dataclass
class Finding:
    code: str
    severity: str
    message: str
    pointer: str = ""
    animation: str | None = None
    node: str | None = None
    time: float | None = None
    key: int | None = None

    def to_dict(self) -> dict:
        return asdict(self)


class Rule:
    code = ""
    severity = "error"
    description = ""

    def check(self, scene: Scene):  # pragma: no cover - interface
        raise NotImplementedError

    def finding(self, message: str, **where) -> Finding:
        return Finding(self.code, self.severity, message, **where)


def _channels(scene: Scene):
    for anim in scene.animations:
        for ch in anim.channels:
            yield anim, ch


class NonUnitQuaternion(Rule):
    code = "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"
    severity = "error"
    description = f"rotation keys must be unit quaternions (|‖q‖ - 1| ≤ {UNIT_TOLERANCE})"

    def check(self, scene):
        for anim, ch in _channels(scene):
            err = ch.track.meta.get("max_norm_error")
            if ch.path == "rotation" and err is not None and err > UNIT_TOLERANCE:
                k = ch.track.meta.get("max_norm_error_key", 0)
                yield self.finding(
                    f"{anim.label} / {scene.node_name(ch.node)} rotation: key {k} has length "
                    f"{1 + err:.5f} (or {1 - err:.5f}), off unit by {err:.5f}",
                    pointer=f"/accessors/{ch.track.meta.get('output')}", animation=anim.label,
                    node=scene.node_name(ch.node), time=float(ch.track.times[k]), key=k)


class InputWithoutBounds(Rule):
    code = "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS"
    severity = "error"
    description = "animation input accessors must define min and max"

    def check(self, scene):
        seen = set()
        for anim, ch in _channels(scene):
            acc = ch.track.meta.get("input")
            if ch.track.meta.get("input_has_bounds") is False and acc not in seen:
                seen.add(acc)
                yield self.finding(f"{anim.label}: input accessor {acc} has no min/max",
                                   pointer=f"/accessors/{acc}", animation=anim.label,
                                   node=scene.node_name(ch.node))


class NegativeInput(Rule):
    code = "ACCESSOR_ANIMATION_INPUT_NEGATIVE"
    severity = "error"
    description = "animation key times must not be negative"

    def check(self, scene):
        for anim, ch in _channels(scene):
            if ch.track.times[0] < 0:
                yield self.finding(f"{anim.label} / {scene.node_name(ch.node)} {ch.path}: key 0 at "
                                   f"{ch.track.times[0]:g} s is negative",
                                   pointer=f"/accessors/{ch.track.meta.get('input')}", animation=anim.label,
                                   node=scene.node_name(ch.node), time=float(ch.track.times[0]), key=0)


class OppositeHemispheres(Rule):
    code = "TWEENKIT_ROTATION_HEMISPHERE_FLIP"
    severity = "warning"
    description = "adjacent rotation keys in opposite hemispheres (dot < 0) spin nlerp players the long way"

    def check(self, scene):
        for anim, ch in _channels(scene):
            if ch.path != "rotation" or ch.track.keys < 2:
                continue
            d = np.sum(ch.track.values[1:] * ch.track.values[:-1], axis=1)
            bad = np.flatnonzero(d < 0)
            if len(bad):
                k = int(bad[0]) + 1
                yield self.finding(f"{anim.label} / {scene.node_name(ch.node)} rotation: {len(bad)} adjacent "
                                   f"key pair(s) with dot < 0, first at key {k}",
                                   pointer=f"/accessors/{ch.track.meta.get('output')}", animation=anim.label,
                                   node=scene.node_name(ch.node), time=float(ch.track.times[k]), key=k)


RULES: tuple[Rule, ...] = (NonUnitQuaternion(), InputWithoutBounds(), NegativeInput(), OppositeHemispheres())


def check_scene(scene: Scene, rules=RULES) -> list[Finding]:
    """Run every rule over a scene; findings in rule order."""
    return [f for rule in rules for f in rule.check(scene)]
