"""What is measured on scenes: angular, world-space and skinned-vertex error, gimbal-lock risk, and the description `inspect` prints."""
