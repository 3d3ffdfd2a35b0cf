"""Animation data rules: small classes with a code, a default severity and a
one-line description (usdchecker style). They return findings as data; the
library never prints or warns.

Two kinds of rule, by what they read:

* **Document rules** (``scope = "document"``, glTF only) read the raw JSON
  and the decoded accessors of a :class:`~tweenkit.io.gltf.document.GltfDocument`
  (:class:`DocumentContext`). They work on files the strict reader
  (:func:`tweenkit.load`) refuses, so a file with non-increasing times, a
  count mismatch or an unresolved reference gets findings instead of a bare
  error. Where the Khronos glTF-Validator has a code for the condition, the
  rule uses that exact code string. Like the validator, the data rules
  (negative or non-increasing times, non-unit quaternions, NaN) only read
  accessors that hold data (a ``bufferView`` or ``sparse``); an animation
  accessor without data reads as zeros, which
  ``TWEENKIT_SAMPLER_ACCESSOR_WITHOUT_DATA`` reports when the zeros break the
  sampler.
* **Scene rules** (``scope = "scene"``) read a loaded
  :class:`~tweenkit.model.scene.Scene` (glTF or USD, :class:`SceneContext`): what
  the validator leaves open (hemisphere flips, zero-length paths, redundant
  keys, key density against the target fps, gaps, channel ranges, USD Euler
  jumps and time-code rate).

``threshold`` and ``check`` pseudo-rules are emitted by :mod:`tweenkit.pipelines.check`
(the error thresholds, and the note that a refused file was not measured);
they are listed here so they can be listed and configured like the others.

Configuration (:class:`RuleConfig`): ``ignore`` and ``only`` take codes or
``fnmatch`` patterns (``TWEENKIT_*``); ``severity`` maps a code (or pattern)
to ``error``, ``warning``, ``info`` or ``off``.

USD metadata the USD rules read (see :mod:`tweenkit.io.usd.read`): a rotation
track's ``ops`` (a list of :class:`~tweenkit.io.usd.curves.RotationOp`:
``op_type``, ``name``, ``times`` in seconds, ``values`` in radians,
``animated``), the channel's ``source["prim"]``, and the document's
``tcps`` / ``tcps_source`` (the resolved timeCodesPerSecond and where it came
from; ``"timeCodesPerSecond"`` in the source means it was authored).

Modules: :mod:`.framework` (Finding, Rule, tolerances), :mod:`.document_model` and
:mod:`.document_rules` (glTF), :mod:`.scene_rules` (glTF or USD), :mod:`.catalogue`
(every rule, in report order), :mod:`.configuration` (RuleConfig) and :mod:`.run`
(running them); :mod:`.data` holds the columns the document rules screen.
"""
from __future__ import annotations

from tweenkit.rules.catalogue import CODES, RULES, RULES_BY_CODE
from tweenkit.rules.configuration import (
    ALL_RULES,
    RuleConfig,
    check_codes,
    make_config,
    match_codes,
    parse_severity,
    split_codes,
)
from tweenkit.rules.framework import LEVELS, SEVERITIES, UNIT_TOLERANCE, Finding, Rule
from tweenkit.rules.run import (
    check_document,
    check_scene,
    describe_rules,
    scene_findings,
    sort_findings,
)

__all__ = ["ALL_RULES", "CODES", "LEVELS", "RULES", "RULES_BY_CODE", "SEVERITIES", "UNIT_TOLERANCE", "Finding",
           "Rule", "RuleConfig", "check_codes", "check_document", "check_scene", "describe_rules", "make_config",
           "match_codes", "parse_severity", "scene_findings", "sort_findings", "split_codes"]
