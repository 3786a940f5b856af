"""WrenchRateLimit: each component's rate within the contact's rate limits."""

import numpy as np

from seiko.limits import WrenchRateLimit


def test_the_box_is_the_contacts_rate_limits(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    foot = seiko.effectors["left_foot"]
    limit = WrenchRateLimit(foot)
    lower, upper = limit.bounds(lin)
    assert np.array_equal(upper, [60.0] * 3 + [2.4] * 3) and np.array_equal(lower, -upper)
    assert limit.columns(lin.variables) == lin.variables.of_contact("left_foot")
    assert limit.active_name(lin, 2, True) == "rate/left_foot"
