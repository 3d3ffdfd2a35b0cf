"""Compressed glTF data: Draco meshes and EXT_meshopt_compression."""
