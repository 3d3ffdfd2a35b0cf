# pre-commit hooks of tweenkit (https://pre-commit.com): `repo` = this repository, `rev` = a tag or commit.
# tweenkit-check runs `tweenkit check` over the staged glTF and USD files: exit 1 (the hook fails) when a
# file breaks an animation rule at error severity, or, when a target rate is set (`fps` in [tool.tweenkit]
# or `args: [--quiet, --fps, "30"]`), when its resampling error exceeds a threshold (--max-angle, default
# 1°); exit 2 when one cannot be read. Settings come from [tool.tweenkit] in the checked repository's
# pyproject.toml, or from `args`.
# usd-core, for USD files, is a dependency of tweenkit: the hook's environment has it.
- id: tweenkit-check
  name: tweenkit check
  description: Check animated glTF 2.0 and USD files (animation data rules; resampling error at a set rate).
  entry: tweenkit check
  args: [--quiet]
  language: python
  files: '(?i)\.(gltf|glb|usd|usda|usdc|usdz)$'
  types: [file]
  pass_filenames: true
