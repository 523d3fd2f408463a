"""Teachers written in Python for the bridge tests: `--teacher
python:tests/python/efs_test_teachers.py:point_teacher`."""

import numpy as np


def point_teacher(obs):
    """EfsTest/Point-v0: push against d = x + 2 v, stay when it is small.

    obs is an (m, 2) array; the scores an (m, 3) array (left, stay, right)."""
    d = obs[:, 0] + 2.0 * obs[:, 1]
    return np.stack([d, 0.05 - np.abs(d), -d], axis=1)


def wrong_shape(obs):
    """Two scores for a three-action environment."""
    return np.zeros((obs.shape[0], 2))
