"""The continuation's options and argument checks (flycas.periodic.orbit_continuation), without a branch: every
option's documented range with its closed and open ends, and the one-line message that names the option, the value
and the range."""

import math

import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.periodic.bifurcation import KINDS
from flycas.periodic.orbit_continuation import ContinuationOptions, check_bounds, check_steps, check_value


def test_defaults_are_the_documented_ones():
    o = ContinuationOptions()
    assert (o.step, o.min_step, o.max_step, o.max_newton_iter, o.fast_iter, o.grow, o.shrink) == (
        0.05, 1e-6, 0.5, 8, 3, 1.5, 0.5)
    assert (o.max_angle_deg, o.newton_tol, o.locate_tol, o.homoclinic_period_ratio) == (20.0, 1e-11, 1e-11, 1e3)
    assert o.detect == KINDS == ("fold", "period_doubling", "neimark_sacker", "branch_point")


@pytest.mark.parametrize("name, bad, good, allowed", [
    ("step", [0.0, -0.1, True, "0.1", math.nan, None], [1e-6, 0.5], "(0, inf]"),
    ("min_step", [0.0, -1e-9], [1e-12], "(0, inf]"),
    ("max_step", [0.0, -1.0], [0.05, 7.0], "(0, inf]"),
    ("newton_tol", [0.0, -1e-12, False], [1e-14, 1.0], "(0, inf]"),
    ("locate_tol", [0.0, "1e-9"], [1e-3], "(0, inf]"),
    ("max_angle_deg", [0.0, 90.0000001, 180.0], [90.0, 1e-3, 45], "(0, 90]"),
    ("shrink", [0.0, 0.995, 1.0], [0.99, 0.01], "(0, 0.99]"),
    ("homoclinic_period_ratio", [0.0, -5.0, math.inf * -1], [1e6], "(0, inf]"),
])
def test_positive_options_and_their_ranges(name, bad, good, allowed):
    """Each positive option: the value's range end included (step = max_step, max_angle_deg = 90, shrink = 0.99)
    and excluded (0), booleans, strings and nan refused with the option's name, its value and the range."""
    base = {"step": 0.05, "min_step": 1e-6, "max_step": 0.5}
    for v in good:
        kw = dict(base, **{name: v})
        if name == "step":
            kw["max_step"] = max(0.5, v)
        if name == "max_step":
            kw["step"] = min(0.05, v)
        assert getattr(ContinuationOptions(**kw), name) == v
    for v in bad:
        with pytest.raises(FlycasError) as e:
            ContinuationOptions(**{name: v})
        assert str(e.value) == f"ContinuationOptions.{name} = {v!r}: expected a number in {allowed}"


def test_homoclinic_ratio_must_exceed_one():
    """The period ratio compares with the smallest period met: a ratio <= 1 would end every branch at once."""
    for v in (1.0, 0.5):
        with pytest.raises(FlycasError, match=r"^ContinuationOptions.homoclinic_period_ratio = [\d.]+: expected a "
                                              r"number > 1$"):
            ContinuationOptions(homoclinic_period_ratio=v)
    assert ContinuationOptions(homoclinic_period_ratio=1.0000001).homoclinic_period_ratio == 1.0000001


def test_step_must_lie_between_min_step_and_max_step():
    """min_step <= step <= max_step, both ends included, with the three values in the message."""
    assert ContinuationOptions(step=0.1, min_step=0.1, max_step=0.1).step == 0.1
    for kw in ({"step": 0.6}, {"step": 1e-7}, {"min_step": 0.06}, {"max_step": 0.04}):
        with pytest.raises(FlycasError) as e:
            ContinuationOptions(**kw)
        o = {"step": 0.05, "min_step": 1e-6, "max_step": 0.5, **kw}
        assert str(e.value) == (f"ContinuationOptions: expected min_step <= step <= max_step, got {o['min_step']:g}, "
                                f"{o['step']:g}, {o['max_step']:g}")


def test_grow_and_the_iteration_limits():
    """grow in [1, 10] (both ends included: 1 = a fixed step); max_newton_iter and fast_iter integers in
    [1, 1000] (not booleans, not floats)."""
    for v in (1, 1.0, 10.0, 2.5):
        assert ContinuationOptions(grow=v).grow == v
    for v in (0.999, 10.001, True, "2", None):
        with pytest.raises(FlycasError) as e:
            ContinuationOptions(grow=v)
        assert str(e.value) == f"ContinuationOptions.grow = {v!r}: expected a number in [1, 10]"
    for name in ("max_newton_iter", "fast_iter"):
        for v in (1, 1000, 7):
            assert getattr(ContinuationOptions(**{name: v}), name) == v
        for v in (0, 1001, -3, True, 3.0, "3"):
            with pytest.raises(FlycasError) as e:
                ContinuationOptions(**{name: v})
            assert str(e.value) == f"ContinuationOptions.{name} = {v!r}: expected an integer in [1, 1000]"


def test_detect_is_a_tuple_of_known_kinds():
    """Any iterable of kinds is kept as a tuple in its order (a list would make the frozen options unhashable); an
    unknown kind is named with the allowed ones."""
    o = ContinuationOptions(detect=["neimark_sacker", "fold"])
    assert o.detect == ("neimark_sacker", "fold") and hash(o) == hash(ContinuationOptions(detect=("neimark_sacker",
                                                                                                   "fold")))
    assert ContinuationOptions(detect=()).detect == ()
    with pytest.raises(FlycasError) as e:
        ContinuationOptions(detect=("fold", "hopf"))
    assert str(e.value) == ("ContinuationOptions.detect: 'hopf' is not one of fold, period_doubling, neimark_sacker, "
                            "branch_point")


def test_max_steps_is_an_integer_in_one_to_a_million():
    for v in (1, 10 ** 6, np.int64(40)):
        assert check_steps(v) == int(v) and type(check_steps(v)) is int
    for v in (0, 10 ** 6 + 1, -1, True, 2.0, "5", None):
        with pytest.raises(FlycasError) as e:
            check_steps(v)
        assert str(e.value) == f"max_steps = {v!r}: expected an integer in [1, 1000000]"


def test_a_stop_value_is_a_finite_number_of_the_parameter():
    assert check_value("mu", "2.5", "stop") == 2.5 and check_value("mu", np.float32(0.5), "stop") == 0.5
    for v, why in ((None, "expected a number (a value of mu)"), ("abc", "expected a number (a value of mu)"),
                   ([1.0], "expected a number (a value of mu)"), (math.inf, "expected a finite value of mu"),
                   (math.nan, "expected a finite value of mu")):
        with pytest.raises(FlycasError) as e:
            check_value("mu", v, "stop")
        assert str(e.value) == f"stop = {v!r}: {why}"


def test_bounds_are_a_finite_interval_around_the_start():
    """(lo, hi) with lo < hi finite, containing the start (its ends included); None means no bounds."""
    assert check_bounds("mu", None, 1.0) is None
    assert check_bounds("mu", (0, 2), 1.0) == (0.0, 2.0) and check_bounds("mu", [1.0, 2.0], 1.0) == (1.0, 2.0)
    assert check_bounds("mu", (0.0, 1.0), 1.0) == (0.0, 1.0)
    for b in ((1.0,), (0.0, 1.0, 2.0), "ab", 3.0, (None, 1.0)):
        with pytest.raises(FlycasError) as e:
            check_bounds("mu", b, 0.5)
        assert str(e.value) == f"bounds = {b!r}: expected (lo, hi) for mu"
    for b in ((1.0, 1.0), (2.0, 1.0), (-math.inf, 1.0), (0.0, math.nan)):
        with pytest.raises(FlycasError) as e:
            check_bounds("mu", b, 0.5)
        assert str(e.value) == f"bounds = {b!r}: expected finite lo < hi for mu"
    for start in (-0.5, 2.5):
        with pytest.raises(FlycasError) as e:
            check_bounds("mu", (0.0, 2.0), start)
        assert str(e.value) == f"bounds = (0, 2): the start mu = {start:.10g} lies outside them"
