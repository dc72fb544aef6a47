"""The semaphore's colour rule, one value at a time and as arrays."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fatigue_auction.twin.semaphore import SemaphoreConfig

SEMAPHORE = SemaphoreConfig(green_max=0.25, red_min=0.40)


def test_the_thresholds_by_hand():
    assert [SEMAPHORE.colour(f) for f in (0.0, 0.25, 0.2500001, 0.3999999, 0.40, 1.0)] == [0, 0, 1, 1, 2, 2]


@given(st.lists(st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.25, 0.40])), max_size=50))
def test_colours_of_an_array_are_each_values_colour(values):
    codes = SEMAPHORE.colours(np.asarray(values, dtype=float))
    assert codes.dtype == np.int8 and codes.tolist() == [SEMAPHORE.colour(f) for f in values]
