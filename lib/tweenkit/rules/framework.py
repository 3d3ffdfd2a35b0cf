"""The rule framework: severities and tolerances, :class:`Finding`, :class:`Rule`, and the
safe access to raw JSON every rule uses (any value of a glTF may have any type)."""
from __future__ import annotations

from dataclasses import dataclass, fields

from tweenkit.io.gltf.accessors import COMPONENT_DTYPE, COMPONENT_NAME, TYPE_WIDTH

SEVERITIES = ("error", "warning", "info")
#: What ``--severity CODE=LEVEL`` accepts.
LEVELS = SEVERITIES + ("off",)

#: The validator's tolerance on |‖q‖ - 1| for rotation outputs.
UNIT_TOLERANCE = 0.00769
#: Two keys are duplicates when every component differs by at most this
#: (rotations compared up to sign: q and -q are the same rotation).
DUPLICATE_TOLERANCE = 1e-6
#: A rotation path whose un-normalized length comes below this "passes through zero".
ZERO_PATH_TOLERANCE = 1e-2
#: A gap between keys longer than this many median spacings is reported.
GAP_FACTOR = 10.0
#: Samples per interval when looking for a CUBICSPLINE rotation's smallest length.
CUBIC_SAMPLES = 64
#: Time tolerance (seconds) for "starts after" / "ends before" its animation.
TIME_TOLERANCE = 1e-6

GLTF_PATHS = ("translation", "rotation", "scale", "weights")
INTERPOLATIONS = ("STEP", "LINEAR", "CUBICSPLINE")
TRS = ("translation", "rotation", "scale")


@dataclass
class Finding:
    """One thing a rule found. ``pointer`` is the JSON pointer (glTF) or prim /
    attribute path (USD) of the problem; ``channel`` the channel's own pointer
    when the finding concerns one channel; ``time`` is seconds and ``key`` the
    key index, when the finding concerns a key."""

    code: str
    severity: str
    message: str
    pointer: str = ""
    animation: str | None = None
    node: str | None = None
    time: float | None = None
    key: int | None = None
    channel: str | None = None

    def to_dict(self) -> dict:
        # Every field is a str, number or None: a shallow dict in field order is what
        # dataclasses.asdict returns, without its recursive copy (paid per finding).
        return {name: getattr(self, name) for name in _FINDING_FIELDS}


_FINDING_FIELDS = tuple(f.name for f in fields(Finding))


class Rule:
    """A rule: ``code``, default ``severity``, one-line ``description`` and ``scope``
    (``"document"``, ``"scene"``, ``"threshold"`` or ``"check"``). ``check`` yields
    findings for a :class:`DocumentContext` or :class:`SceneContext`."""

    code = ""
    severity = "error"
    description = ""
    scope = "scene"
    #: True when the code is the Khronos glTF-Validator's own.
    validator = False

    def check(self, ctx):  # pragma: no cover - interface
        return iter(())

    def finding(self, message: str, **where) -> Finding:
        return Finding(self.code, self.severity, message, **where)


# ---------------------------------------------------------------------------------------------
# Safe access to raw JSON (any value may have any type)


def as_list(v) -> list:
    return v if isinstance(v, list) else []


def as_dict(v) -> dict:
    return v if isinstance(v, dict) else {}


def as_index(v) -> int | None:
    return v if isinstance(v, int) and not isinstance(v, bool) and v >= 0 else None


def fmt_g(x: float) -> str:
    return f"{x:.6g}"


def span_text(times, k0: int, k1: int) -> str:
    if times is None or not 0 <= k0 < len(times) or not 0 <= k1 < len(times):
        return ""
    return f" ({fmt_g(times[k0])}–{fmt_g(times[k1])} s)"


def at_text(times, k: int) -> str:
    return f" at {fmt_g(times[k])} s" if times is not None and 0 <= k < len(times) else ""


def key_time(times, k: int):
    return float(times[k]) if times is not None and 0 <= k < len(times) else None

def format_of(acc: dict) -> str:

    ct = acc.get("componentType")
    name = COMPONENT_NAME.get(ct, repr(ct)) if isinstance(ct, int) else repr(ct)
    return f"{acc.get('type')!s} {name}{' normalized' if acc.get('normalized') else ''}"


def known_format(acc: dict) -> bool:

    ct, ty = acc.get("componentType"), acc.get("type")
    return isinstance(ct, int) and ct in COMPONENT_DTYPE and isinstance(ty, str) and ty in TYPE_WIDTH
