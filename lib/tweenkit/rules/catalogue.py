"""The catalogue: every rule in report order (:data:`RULES`, :data:`RULES_BY_CODE`,
:data:`CODES`), with the pseudo-rules :mod:`tweenkit.pipelines.check` emits."""
from __future__ import annotations

from tweenkit.rules.document_rules import (
    BufferViewTooLong,
    DuplicateTargets,
    InputInvalidFormat,
    InputNegative,
    InputNonIncreasing,
    InputTooFewElements,
    InputWithoutBounds,
    InvalidFloat,
    NonUnitQuaternion,
    OutputInvalidCount,
    OutputInvalidFormat,
    SamplerAccessorEmpty,
    SamplerAccessorWithByteStride,
    SamplerAccessorWithoutData,
    SceneDuplicateNode,
    SceneInvalidIndex,
    SceneNonRootNode,
    SceneTypeMismatch,
    TargetNodeMatrix,
    TargetNodeSkin,
    UnknownInterpolation,
    UnresolvedReference,
    WeightsNoMorphs,
)
from tweenkit.rules.framework import Rule
from tweenkit.rules.scene_rules import (
    ChannelEndsEarly,
    ChannelStartsLate,
    ConstantTrack,
    DenserThanFps,
    DuplicateKeys,
    LongGap,
    OppositeHemispheres,
    ThroughZero,
    UsdEulerJump,
    UsdTcpsNotAuthored,
)

# Pseudo-rules: emitted by tweenkit.pipelines.check, listed and configured like the others.


class MaxAngleExceeded(Rule):
    code = "TWEENKIT_MAX_ANGLE_EXCEEDED"
    scope = "threshold"
    description = "the resampled curve strays from the source by more than `max_angle_deg` (degrees)"


class MaxDistanceExceeded(Rule):
    code = "TWEENKIT_MAX_DISTANCE_EXCEEDED"
    scope = "threshold"
    description = "a virtual vertex at the shell distance strays by more than `max_distance` (scene units)"


class MaxWeightExceeded(Rule):
    code = "TWEENKIT_MAX_WEIGHT_EXCEEDED"
    scope = "threshold"
    description = "a morph-target weight of the resampled curve strays from the source by more than `max_weight` (absolute)"


class NotMeasured(Rule):
    code = "TWEENKIT_NOT_MEASURED"
    severity = "info"
    scope = "check"
    description = "spec errors stop tweenkit from reading the animation, so it was not resampled or measured"


#: Every rule, in the order findings are reported.
RULES: tuple[Rule, ...] = (
    UnresolvedReference(), SceneTypeMismatch(), SceneInvalidIndex(), SceneDuplicateNode(), SceneNonRootNode(),
    SamplerAccessorEmpty(), UnknownInterpolation(), InputInvalidFormat(), InputWithoutBounds(),
    InputTooFewElements(), SamplerAccessorWithByteStride(), OutputInvalidFormat(), OutputInvalidCount(),
    DuplicateTargets(), BufferViewTooLong(), TargetNodeMatrix(), WeightsNoMorphs(), TargetNodeSkin(),
    InputNegative(), InputNonIncreasing(), InvalidFloat(), NonUnitQuaternion(), SamplerAccessorWithoutData(),
    OppositeHemispheres(), ThroughZero(), DuplicateKeys(), ConstantTrack(), DenserThanFps(), LongGap(),
    ChannelStartsLate(), ChannelEndsEarly(), UsdEulerJump(), UsdTcpsNotAuthored(),
    MaxAngleExceeded(), MaxDistanceExceeded(), MaxWeightExceeded(), NotMeasured(),
)
RULES_BY_CODE = {r.code: r for r in RULES}
CODES = tuple(RULES_BY_CODE)
