"""The composition notes of a USD stage name the same example on every run (pxr lists its
errors in no fixed order: it composes in parallel)."""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import require_module


class _Error:
    def __init__(self, text, kind):
        self.text, self.errorType, self.rootSite = text, kind, None

    def __str__(self):
        return self.text


class _Stage:
    def __init__(self, errors):
        self.errors = errors

    def GetCompositionErrors(self):
        return list(self.errors)


def test_the_example_and_the_refusal_do_not_depend_on_pxrs_order():
    pxr = require_module("pxr.Pcp")
    from tweenkit.errors import InputError
    from tweenkit.io.usd.stage import composition_problems

    other = pxr.ErrorType_UnresolvedPrimPath
    errors = [_Error("Unresolved reference prim path </b>", other), _Error("Unresolved reference prim path </a>", other)]
    notes = {tuple(composition_problems(_Stage(order), Path("s.usda"))) for order in (errors, errors[::-1])}
    assert notes == {("2 composition error(s) in the stage (first: Unresolved reference prim path </a>)",)}
    missing = [_Error("Could not open asset @z.usda@", pxr.ErrorType_InvalidAssetPath),
               _Error("Could not open asset @y.usda@", pxr.ErrorType_InvalidAssetPath)]
    for order in (missing, missing[::-1]):
        with pytest.raises(InputError, match="@y.usda@"):
            composition_problems(_Stage(order), Path("s.usda"))
