"""The animation model: tracks and their evaluation (glTF Appendix C), the format-neutral scene, world poses, dense sampling and the vectorized kernels."""
