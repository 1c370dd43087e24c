"""Shared test set-up: darkdrawer is imported first, so it picks the headless GL backend."""

import darkdrawer  # noqa: F401  (must precede any mujoco import)
