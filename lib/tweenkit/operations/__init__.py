"""What changes a scene: resample onto a frame grid, reduce redundant keys, repair what has one repair."""
