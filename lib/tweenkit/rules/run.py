"""Running the rules: over a glTF document, over a loaded scene, and their listing."""
from __future__ import annotations

from tweenkit.errors import InputError
from tweenkit.rules.catalogue import RULES
from tweenkit.rules.configuration import ALL_RULES, RuleConfig
from tweenkit.rules.document_model import DocumentContext
from tweenkit.rules.framework import SEVERITIES, Finding
from tweenkit.rules.scene_rules import SceneContext

# ---------------------------------------------------------------------------------------------
# Running the rules


def check_document(doc, config: RuleConfig = ALL_RULES, fps: float | None = None,
                   rules=RULES) -> tuple[list[Finding], InputError | None]:
    """Run the document rules over a :class:`~tweenkit.io.gltf.document.GltfDocument`.

    Returns the findings (configured severities) and the first accessor that
    could not be decoded with no finding to explain it (its InputError), or None.
    """
    ctx = DocumentContext(doc, fps)
    found = []
    for rule in config.enabled(rules):
        if rule.scope == "document":
            found += list(rule.check(ctx))
    return config.apply(found), ctx.unreadable()


def scene_findings(scene, config: RuleConfig = ALL_RULES, fps: float | None = None, rules=RULES) -> list[Finding]:
    """Run the scene rules over a loaded :class:`~tweenkit.model.scene.Scene` (glTF or USD)."""
    ctx = SceneContext(scene, fps)
    found = []
    for rule in config.enabled(rules):
        if rule.scope == "scene":
            found += list(rule.check(ctx))
    return config.apply(found)


def check_scene(scene, rules=RULES, config: RuleConfig = ALL_RULES, fps: float | None = None) -> list[Finding]:
    """Every rule over a loaded scene: the document rules too when it is glTF. Findings in rule order."""
    found = []
    if scene.format == "gltf" and scene.document is not None:
        found, _ = check_document(scene.document, config, fps, rules)
    return found + scene_findings(scene, config, fps, rules)


def sort_findings(findings) -> list[Finding]:
    """Errors first, then warnings, then infos; rule order within a severity."""
    rank = {s: i for i, s in enumerate(SEVERITIES)}
    return sorted(findings, key=lambda f: rank.get(f.severity, len(rank)))


def describe_rules(config: RuleConfig = ALL_RULES) -> list[dict]:
    """Every rule as data: code, default severity, effective severity ("off" when disabled),
    scope, whether the code is the validator's, and the description."""
    return [{"code": r.code, "severity": r.severity, "effective": config.level(r.code) or "off",
             "scope": r.scope, "validator": r.validator, "description": r.description} for r in RULES]
