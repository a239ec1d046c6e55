"""Shared fixtures: a seeded random generator (no global random state)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen: no display here, no GLFW warning

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)
