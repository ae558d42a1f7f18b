"""Interval arithmetic: every real value of an expression on a box lies in its interval."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mimopi._interval import Interval, IntervalError, array_bounds, interval_array

finite = st.floats(min_value=-50, max_value=50, allow_nan=False)


@st.composite
def interval_and_points(draw, lo=-50.0, hi=50.0):
    a = draw(st.floats(min_value=lo, max_value=hi))
    w = draw(st.floats(min_value=0.0, max_value=min(20.0, hi - a)))
    b = min(a + w, hi)
    ts = draw(st.lists(st.floats(min_value=0.0, max_value=1.0), min_size=1, max_size=8))
    return Interval(a, b), [a + t * (b - a) for t in ts] + [a, b]


def _inside(iv, x):
    return iv.lo <= x <= iv.hi


@settings(max_examples=200, deadline=None)
@given(interval_and_points(), interval_and_points())
def test_arithmetic_encloses(xa, ya):
    X, xs = xa
    Y, ys = ya
    for x in xs:
        for y in ys[:3]:
            assert _inside(X + Y, x + y)
            assert _inside(X - Y, x - y)
            assert _inside(X * Y, x * y)
            assert _inside(2.5 - X, 2.5 - x)
            assert _inside(-X, -x)
            if not (Y.lo <= 0 <= Y.hi) and min(abs(Y.lo), abs(Y.hi)) > 1e-6:
                assert _inside(X / Y, x / y)
        assert _inside(X * X, x * x)
        assert (X * X).lo >= 0  # the same object squared, not X times an independent copy
        for n in (2, 3, 4, 5):
            assert _inside(X**n, x**n)
        assert _inside(abs(X), abs(x))


@settings(max_examples=200, deadline=None)
@given(interval_and_points(-20.0, 20.0))
def test_functions_enclose(xa):
    X, xs = xa
    for x in xs:
        assert _inside(X.sin(), math.sin(x))
        assert _inside(X.cos(), math.cos(x))
        assert _inside(X.arctan(), math.atan(x))
        assert _inside(X.exp(), math.exp(x))
        assert _inside(X.tanh(), math.tanh(x))
        assert _inside(X.cosh(), math.cosh(x))
        if X.lo > 0:
            assert _inside(X.log(), math.log(x))
            assert _inside(X.sqrt(), math.sqrt(x))
            assert _inside(X**0.5, x**0.5)


def test_trig_extrema_and_poles():
    # An interval containing pi/2 reaches sin = 1 exactly; tan over a pole is refused.
    assert Interval(1.0, 2.0).sin().hi == 1.0
    assert Interval(3.0, 3.3).cos().lo == -1.0
    assert Interval(0.1, 0.2).sin().hi < 0.2
    with pytest.raises(IntervalError):
        Interval(1.0, 2.0).tan()
    t = Interval(-0.5, 0.5).tan()
    assert t.lo <= math.tan(-0.5) and t.hi >= math.tan(0.5)


def test_undecidable_operations_raise():
    X = Interval(-1.0, 1.0)
    for op in (lambda: X < 0, lambda: X > 0, lambda: float(X), lambda: bool(X)):
        with pytest.raises(IntervalError):
            op()
    with pytest.raises(IntervalError):
        1.0 / X
    with pytest.raises(IntervalError):
        Interval(-1.0, 1.0).log()


def test_runs_through_numpy_code():
    lo = np.array([[-0.3, 0.1], [0.2, 0.5]])
    hi = lo + 0.1
    X = interval_array(lo, hi)
    out = 0.4 * np.sin(np.pi / 12 - X[:, 1]) + np.cos(X[:, 0]) ** 2
    a, b = array_bounds(out)
    for t in np.linspace(0, 1, 7):
        x = lo + t * (hi - lo)
        v = 0.4 * np.sin(np.pi / 12 - x[:, 1]) + np.cos(x[:, 0]) ** 2
        assert np.all(a <= v) and np.all(v <= b)
    # Float arrays pass through as points.
    f_lo, f_hi = array_bounds(np.array([1.0, 2.0]))
    assert np.array_equal(f_lo, f_hi)
