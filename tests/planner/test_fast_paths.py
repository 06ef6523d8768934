"""The planner's fast paths give what the plain definitions give: the contact share of a side by
order statistic against numpy's interpolated quantile."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from services.planner.antipodal import outermost

coordinates = st.lists(st.floats(-0.25, 0.25, allow_nan=False), min_size=1, max_size=60)


@settings(max_examples=300, deadline=None)
@given(values=coordinates, share=st.floats(0.01, 1.0), sign=st.sampled_from([-1.0, 1.0]),
       rounded=st.booleans())
def test_outermost_is_the_quantile_share(values, share, sign, rounded):
    x = np.round(np.array(values), 2) if rounded else np.array(values)   # rounded: many ties
    expected = sign * x >= np.quantile(sign * x, 1.0 - share)
    np.testing.assert_array_equal(outermost(x, share, sign), expected)
