"""The two directions of ``convert``: a USD stage from a glTF, a glTF document from USD."""
