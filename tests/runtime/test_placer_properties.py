"""Property-based: any frame given to LabelPlacer gives a placement or a PlacerInputError, never another error."""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rllabel.envs.config import env_config
from rllabel.runtime import LabelPlacer, PlacerInputError


def still(own, neigh, mask):
    return np.zeros((own.shape[0], 2))


VALUES = st.floats(allow_nan=True, allow_infinity=True, width=64)
FRAME = st.integers(0, 6).flatmap(lambda n: st.tuples(
    st.one_of(st.lists(st.integers(0, 8), min_size=n, max_size=n), st.lists(st.text(max_size=2), min_size=n, max_size=n)),
    st.one_of(arrays(np.float64, st.sampled_from([(n, 2), (n, 3), (n + 1, 2), (n,)]), elements=VALUES),
              st.just("junk")),
    st.one_of(st.none(), arrays(np.float64, (n, 2), elements=VALUES)),
    st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(True), st.just("0.1"), st.just(0.02)),
))


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames=st.lists(FRAME, min_size=1, max_size=3))
def test_any_frame_places_or_raises_placer_input_error(frames):
    placer = LabelPlacer(still, config=env_config("nba"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no numpy overflow or invalid-value warning leaks
        for ids, pos, vel, dt in frames:
            try:
                out = placer.update(ids, pos, vel, dt=dt)
            except PlacerInputError:
                continue
            assert np.isfinite(out.label_pos).all() and len(out.ids) == out.label_pos.shape[0]
