"""Choice types shared by the commands."""
from __future__ import annotations

from enum import Enum


class Method(str, Enum):
    auto = "auto"
    slerp = "slerp"
    lerp = "lerp"
    euler = "euler"


class Order(str, Enum):
    XYZ = "XYZ"
    XZY = "XZY"
    YXZ = "YXZ"
    YZX = "YZX"
    ZXY = "ZXY"
    ZYX = "ZYX"


class Format(str, Enum):
    text = "text"
    json = "json"


class ReportFormat(str, Enum):
    text = "text"
    json = "json"
    csv = "csv"
    markdown = "markdown"


class CheckFormat(str, Enum):
    text = "text"
    json = "json"
    junit = "junit"
