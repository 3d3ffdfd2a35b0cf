"""Pure maths on stacks of rotations: quaternions (x, y, z, w) and the six Euler orders. No files, no scenes."""
