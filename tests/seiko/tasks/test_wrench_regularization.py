"""WrenchTask: a contact's wrench toward its target through its rate, with the switching's weights."""

import numpy as np

from seiko.tasks import WrenchTask


def test_the_rate_pulls_the_wrench_to_its_target_in_one_step(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    foot = seiko.effectors["right_foot"]  # disabling: a heavy pull to zero
    task = WrenchTask(foot)
    assert task.columns(lin.variables) == lin.variables.of_contact("right_foot")
    assert np.array_equal(task.weights(lin), foot.wrench_weight)
    assert foot.wrench_weight[0] > 1e3  # the disabling weight
    assert np.allclose(foot.wrench + lin.dt * task.target(lin), foot.wrench_target)
