"""``check`` results as a SARIF 2.1.0 log (a dict; ``check --format sarif`` prints it as JSON).

SARIF (OASIS, Static Analysis Results Interchange Format) is what GitHub code
scanning reads. One run, tool ``tweenkit``:

* ``tool.driver.rules``: every rule of ``tweenkit rules`` in catalogue order
  (``id`` the code, ``name`` the code in CamelCase, the description as
  ``shortDescription``, and as ``fullDescription``/``help`` with what the rule
  reads), ``defaultConfiguration.level`` from its default severity. A
  severity configured for this run (``severity``, ``ignore``, ``only``) is an
  ``invocations[0].ruleConfigurationOverrides`` entry.
* ``results``: one per finding: ``ruleId`` and ``ruleIndex``, ``level``
  (``error``/``warning``/``note`` for error/warning/info), the message, and one
  location: the file (a URI relative to ``%SRCROOT%``, the working folder,
  when it lies inside it, else an absolute ``file:`` URI; with a
  ``region.startLine`` for a ``.gltf`` pointer), and the JSON pointer or USD
  path as a logical location (``kind``: ``value`` for an array element,
  ``property`` for an object member or a USD attribute, ``object`` for a USD prim).
* a file that could not be read at all is an error ``toolExecutionNotification``
  of the invocation (its findings so far are results), and
  ``executionSuccessful`` is false then.

Validated in the tests against the OASIS schema (tests/lib/report/sarif-schema-2.1.0.json).
"""
from __future__ import annotations

from importlib.metadata import PackageNotFoundError, metadata
from pathlib import Path
from urllib.parse import quote

from tweenkit import __version__
from tweenkit.formats import USD_SUFFIXES
from tweenkit.report.locations import finding_lines, finding_where, relative_path

SCHEMA_URI = "https://docs.oasis-open.org/sarif/sarif/v2.1.0/errata01/os/schemas/sarif-schema-2.1.0.json"
#: The uriBaseId of relative artifact URIs: the working folder (``originalUriBaseIds`` says where it was).
SRCROOT = "%SRCROOT%"
#: tweenkit severity -> SARIF level.
LEVELS = {"error": "error", "warning": "warning", "info": "note"}
#: What a rule of each scope reads, for its full description.
SCOPE_TEXT = {
    "document": "A document rule: it reads the raw glTF JSON and accessors, so it works on files the "
                "reader refuses.",
    "scene": "A scene rule: it reads the loaded scene (glTF or USD).",
    "threshold": "A threshold: check emits it when the resampled curve's error exceeds the limit.",
    "check": "Emitted by check itself.",
}


def rule_name(code: str) -> str:
    """``ACCESSOR_ANIMATION_INPUT_NEGATIVE`` -> ``AccessorAnimationInputNegative``."""
    return "".join(part.capitalize() for part in code.split("_"))


def rule_descriptor(rule: dict) -> dict:
    """A SARIF ``reportingDescriptor`` for one rule of :func:`tweenkit.rules.describe_rules`."""
    origin = " The code is the Khronos glTF-Validator's own." if rule["validator"] else ""
    full = f"{rule['description'][:1].upper()}{rule['description'][1:]}. {SCOPE_TEXT[rule['scope']]}{origin}"
    return {"id": rule["code"], "name": rule_name(rule["code"]),
            "shortDescription": {"text": rule["description"]},
            "fullDescription": {"text": full},
            "help": {"text": f"{full} Configure it with the severity, ignore and only settings "
                             "(`tweenkit rules` lists every rule)."},
            "defaultConfiguration": {"level": LEVELS[rule["severity"]]},
            "properties": {"scope": rule["scope"], "validator": rule["validator"],
                           "tags": ["animation", rule["scope"]]}}


def _overrides(rules: list[dict]) -> list[dict]:
    out = []
    for i, r in enumerate(rules):
        if r["effective"] == r["severity"]:
            continue
        config = {"enabled": False} if r["effective"] == "off" else {"level": LEVELS[r["effective"]]}
        out.append({"descriptor": {"id": r["code"], "index": i}, "configuration": config})
    return out


def artifact_location(file, base) -> dict:
    """``file`` as a SARIF ``artifactLocation``: relative to ``%SRCROOT%`` (``base``) when inside it."""
    rel = relative_path(file, base)
    if rel is not None:
        return {"uri": quote(rel), "uriBaseId": SRCROOT}
    return {"uri": Path(file).absolute().as_uri()}


def logical_kind(where: str, file) -> str:
    """The ``logicalLocation.kind`` of a JSON pointer or a USD path."""
    last = where.rsplit("/", 1)[-1]
    if Path(file).suffix.lower() in USD_SUFFIXES:
        return "property" if "." in last else "object"
    return "value" if last.isdigit() else "property"


def _location(file, base, where: str, line: int | None) -> dict:
    physical = {"artifactLocation": artifact_location(file, base)}
    if line is not None:
        physical["region"] = {"startLine": line}
    location = {"physicalLocation": physical}
    if where:
        location["logicalLocations"] = [{"name": where.rsplit("/", 1)[-1] or where, "fullyQualifiedName": where,
                                         "kind": logical_kind(where, file)}]
    return location


def _results(result, base, index: dict[str, int]) -> list[dict]:
    lines = finding_lines(result)
    out = []
    for f in result.findings:
        where = finding_where(f)
        item = {"ruleId": f.code, "level": LEVELS[f.severity], "message": {"text": f.message},
                "locations": [_location(result.file, base, where, lines.get(where))]}
        if f.code in index:
            item["ruleIndex"] = index[f.code]
        out.append(item)
    return out


def _folder_uri(folder) -> str:
    """A folder's absolute ``file:`` URI, ending in ``/`` (SARIF wants that of a base URI)."""
    uri = Path(folder).absolute().as_uri()
    return uri if uri.endswith("/") else uri + "/"


def _home_page() -> str | None:
    """The project's home page from its installed metadata (``[project.urls]``), if it has one."""
    try:
        meta = metadata("tweenkit")
    except PackageNotFoundError:
        return None
    for entry in meta.get_all("Project-URL") or []:
        label, _, url = entry.partition(",")
        if label.strip().lower() in ("homepage", "home", "repository", "source") and url.strip():
            return url.strip()
    return meta.get("Home-page") or None


def sarif_log(results, rules: list[dict], base) -> dict:
    """The SARIF 2.1.0 log of ``check`` ``results`` (:class:`tweenkit.pipelines.check.FileResult`).

    ``rules`` is :func:`tweenkit.rules.describe_rules` for the run's configuration;
    ``base`` the folder relative file URIs start from (the working folder).
    """
    index = {r["code"]: i for i, r in enumerate(rules)}
    driver = {"name": "tweenkit", "version": __version__, "semanticVersion": __version__,
              "rules": [rule_descriptor(r) for r in rules]}
    home = _home_page()
    if home:
        driver["informationUri"] = home
    notifications = [{"level": "error", "message": {"text": r.error or f"{r.file}: unreadable"},
                      "locations": [{"physicalLocation": {"artifactLocation": artifact_location(r.file, base)}}]}
                     for r in results if r.status == "error"]
    invocation = {"executionSuccessful": not notifications, "workingDirectory": {"uri": _folder_uri(base)}}
    if notifications:
        invocation["toolExecutionNotifications"] = notifications
    overrides = _overrides(rules)
    if overrides:
        invocation["ruleConfigurationOverrides"] = overrides
    run = {"tool": {"driver": driver},
           "originalUriBaseIds": {SRCROOT: {"uri": _folder_uri(base)}},
           "invocations": [invocation],
           "results": [item for r in results for item in _results(r, base, index)],
           "columnKind": "unicodeCodePoints"}
    return {"$schema": SCHEMA_URI, "version": "2.1.0", "runs": [run]}
