"""PostureTask: joints toward the reference, each error clamped."""

import numpy as np
import pytest

from seiko.tasks import PostureTask


def test_the_target_is_the_clamped_posture_error_over_dt(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    reference = seiko.q[7:].copy()
    reference[0] += 1.0  # far: clamped
    reference[1] += 0.01  # near: as it is
    task = PostureTask(10.0, 0.1745, lambda: reference, 7)
    target = task.target(lin)
    assert target[0] == pytest.approx(0.1745 / lin.dt) and target[1] == pytest.approx(0.01 / lin.dt)
    assert np.allclose(target[2:], 0.0)
    assert task.columns(lin.variables) == slice(6, seiko.nv)
    assert np.all(task.weights(lin) == 10.0)
