"""The Wilson interval beside every drawer rate."""

import pytest

from darkdrawer import stats


def test_wilson_interval_known_values():
    # Wilson (1927), z = 1.96: the values worked by hand from the formula (5 of 10: the
    # textbook 0.2366-0.7634)
    assert stats.wilson(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert stats.wilson(5, 10) == pytest.approx((0.23659, 0.76341), abs=1e-5)
    assert stats.wilson(170, 200) == pytest.approx((0.79394, 0.89286), abs=1e-5)
    assert stats.wilson(200, 200)[1] == 1.0
    with pytest.raises(ValueError, match="successes"):
        stats.wilson(3, 2)
