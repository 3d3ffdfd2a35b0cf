"""Hostile USD values: root customData nested far deeper than any tool writes, and a clip
variant set whose variants × prims is out of proportion to the file (each variant recomposes
the stage). The one place: ``io/usd/clips.py`` (``_flat``, ``_check_proportion``)."""
from __future__ import annotations

from hostile.cases import Case


def deep_custom_data(folder, depth: int = 1200):
    """A root prim whose customData nests ``depth`` dictionaries, with the clip variant set that
    makes ``compare`` read the root's customData."""
    body = "{ int leaf = 1 }"
    for i in range(1, depth):
        body = "{ dictionary d%d = %s }" % (i, body)
    (folder / "deep.usda").write_text(f'''#usda 1.0
(
    defaultPrim = "Root"
)
def Xform "Root" (
    customData = {{
        dictionary tweenkit = {{ dictionary clips = {{ int a = 0 }} }}
        dictionary deep = {body}
    }}
    variantSets = "animation"
    variants = {{ string animation = "a" }}
)
{{
    float3 xformOp:rotateXYZ.timeSamples = {{ 0: (0, 0, 0), 10: (0, 90, 0) }}
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    variantSet "animation" = {{ "a" {{ }} }}
}}
''')
    return folder / "deep.usda"


def many_variants(folder, variants: int = 2000, prims: int = 2000):
    """``variants`` (empty) clip variants on /Root over ``prims`` child Xforms, built with Sdf."""
    from pxr import Sdf

    layer = Sdf.Layer.CreateAnonymous(".usda")
    root = Sdf.CreatePrimInLayer(layer, "/Root")
    root.specifier, root.typeName = Sdf.SpecifierDef, "Xform"
    layer.defaultPrim = "Root"
    attr = Sdf.AttributeSpec(root, "xformOp:rotateXYZ", Sdf.ValueTypeNames.Float3)
    layer.SetTimeSample(attr.path, 0, (0, 0, 0))
    layer.SetTimeSample(attr.path, 10, (0, 90, 0))
    order = Sdf.AttributeSpec(root, "xformOpOrder", Sdf.ValueTypeNames.TokenArray,
                              variability=Sdf.VariabilityUniform)
    order.default = ["xformOp:rotateXYZ"]
    for i in range(prims):
        Sdf.PrimSpec(root, f"p{i}", Sdf.SpecifierDef, "Xform")
    vset = Sdf.VariantSetSpec(root, "animation")
    for k in range(variants):
        Sdf.VariantSpec(vset, f"v{k}")
    root.variantSelections["animation"] = "v0"
    root.variantSetNameList.prependedItems = ["animation"]
    root.customData = {"tweenkit": {"clips": {f"v{k}": k for k in range(variants)}}}
    path = folder / "variants.usda"
    layer.Export(str(path))
    return path


def _compare(make):
    def build(folder):
        name = make(folder).name
        return ["compare", name, name]
    return build


CASES = [
    Case("usd-customdata-1200-deep", _compare(deep_custom_data), 2, says="/Root: customData nests dictionaries",
         timeout=60),
    Case("usd-2000-variants-x-2000-prims", _compare(many_variants), 2,
         says="/Root: 2000 clip variants × 2001 prims", timeout=60),
]
