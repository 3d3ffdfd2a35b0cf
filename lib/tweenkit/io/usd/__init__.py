"""USD: the stage, reading, writing, curves, diagnostics, blend shapes, value clips, .usdz packages."""
