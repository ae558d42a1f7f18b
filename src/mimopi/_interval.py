"""Outward-rounded interval arithmetic that runs through ordinary numpy plant code.

Object arrays of :class:`Interval` pass through ``+ - * / **``, ``np.sin``, ...; a comparison or a
branch raises :class:`IntervalError`. Results are widened by one ulp after IEEE operations and by
:data:`LIBM_ULPS` after libm functions (docs/levels.md).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .exceptions import InputError

#: Assumed accuracy (in ulps) of libm's transcendental functions; results are widened by this much.
LIBM_ULPS = 2

_PI = math.pi
# pi is not a float; a slack on the "does the interval contain an extremum" test
# can only include an extremum that is not there (wider, still sound).
_SLACK = 1e-12


class IntervalError(ArithmeticError):
    """The code cannot be evaluated on intervals (a branch, a pole, a domain error)."""


def _down(x, k=1):
    x = float(x)
    for _ in range(k):
        x = math.nextafter(x, -math.inf)
    return x


def _up(x, k=1):
    x = float(x)
    for _ in range(k):
        x = math.nextafter(x, math.inf)
    return x


def _coerce(x):
    if isinstance(x, Interval):
        return x
    # float/int/np.bool_ first: the ABC check of numbers.Real is slow, and this runs per operation.
    if isinstance(x, (float, int, np.bool_)) or isinstance(x, numbers.Real):
        v = float(x)
        if not math.isfinite(v):
            raise IntervalError("non-finite constant")
        return Interval(v, v)
    return NotImplemented


class Interval:
    """A closed interval ``[lo, hi]`` of reals with outward-rounded arithmetic."""

    __slots__ = ("lo", "hi")

    def __init__(self, lo, hi=None):
        lo = float(lo)
        hi = lo if hi is None else float(hi)
        if not (lo <= hi):  # also catches NaN
            raise IntervalError(f"invalid interval [{lo}, {hi}]")
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise IntervalError("unbounded interval")
        self.lo = lo
        self.hi = hi

    # ---------------------------------------------------------------- basics
    def __repr__(self):
        return f"Interval({self.lo!r}, {self.hi!r})"

    @property
    def width(self):
        return self.hi - self.lo

    def contains(self, x):
        return self.lo <= x <= self.hi

    def _undecidable(self, *args):
        raise IntervalError("comparison or conversion of an interval is undecidable")

    # A comparison is answered when it has one answer for every point of both intervals (so
    # np.maximum, np.clip, np.sign and np.where on such a comparison stay sound); otherwise it raises.
    def _decide(self, other, strict, less):
        o = _coerce(other)
        if o is NotImplemented:
            return o
        a, b = (self, o) if less else (o, self)
        if (a.hi < b.lo) if strict else (a.hi <= b.lo):
            return True
        if (a.lo >= b.hi) if strict else (a.lo > b.hi):
            return False
        raise IntervalError("comparison of overlapping intervals is undecidable")

    def __lt__(self, other):
        return self._decide(other, True, True)

    def __le__(self, other):
        return self._decide(other, False, True)

    def __gt__(self, other):
        return self._decide(other, True, False)

    def __ge__(self, other):
        return self._decide(other, False, False)

    __bool__ = __float__ = __int__ = __index__ = _undecidable

    def __eq__(self, other):  # pragma: no cover - only to keep numpy from guessing
        self._undecidable()

    __hash__ = None

    # ------------------------------------------------------------ arithmetic
    def __pos__(self):
        return self

    def __neg__(self):
        return Interval(-self.hi, -self.lo)

    def __add__(self, other):
        o = _coerce(other)
        if o is NotImplemented:
            return o
        return Interval(_down(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, other):
        o = _coerce(other)
        if o is NotImplemented:
            return o
        return Interval(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, other):
        o = _coerce(other)
        if o is NotImplemented:
            return o
        return o - self

    def __mul__(self, other):
        if other is self:
            return self._even_power(2)
        o = _coerce(other)
        if o is NotImplemented:
            return o
        if o.lo == o.hi == 0.0 or self.lo == self.hi == 0.0:
            return Interval(0.0, 0.0)
        p = (self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi)
        return Interval(_down(min(p)), _up(max(p)))

    __rmul__ = __mul__

    def _reciprocal(self):
        if self.lo <= 0.0 <= self.hi:
            raise IntervalError("division by an interval containing 0")
        return Interval(_down(1.0 / self.hi), _up(1.0 / self.lo))

    def __truediv__(self, other):
        o = _coerce(other)
        if o is NotImplemented:
            return o
        if o.lo <= 0.0 <= o.hi:
            raise IntervalError("division by an interval containing 0")
        p = (self.lo / o.lo, self.lo / o.hi, self.hi / o.lo, self.hi / o.hi)
        return Interval(_down(min(p)), _up(max(p)))

    def __rtruediv__(self, other):
        o = _coerce(other)
        if o is NotImplemented:
            return o
        return o / self

    def reciprocal(self):
        return self._reciprocal()

    def _even_power(self, n):
        a, b = abs(self.lo), abs(self.hi)
        lo_abs = 0.0 if self.lo <= 0.0 <= self.hi else min(a, b)
        hi_abs = max(a, b)
        k = 1 if n == 2 else LIBM_ULPS + n
        return Interval(max(0.0, _down(lo_abs**n, k)), _up(hi_abs**n, k))

    def __pow__(self, other):
        if isinstance(other, Interval):
            if other.lo == other.hi:
                other = other.lo
            else:
                return (other * self.log()).exp()
        if not isinstance(other, numbers.Real):
            return NotImplemented
        y = float(other)
        if y == int(y) and abs(y) <= 64:
            n = int(y)
            if n == 0:
                return Interval(1.0, 1.0)
            if n < 0:
                return (self ** (-n))._reciprocal()
            if n == 1:
                return self
            if n % 2 == 0:
                return self._even_power(n)
            k = LIBM_ULPS + n
            return Interval(_down(self.lo**n, k), _up(self.hi**n, k))
        if self.lo < 0.0 or (self.lo == 0.0 and y < 0):
            raise IntervalError("fractional power of an interval reaching below 0")
        lo, hi = (self.lo**y, self.hi**y) if y > 0 else (self.hi**y, self.lo**y)
        return Interval(max(0.0, _down(lo, LIBM_ULPS)), _up(hi, LIBM_ULPS))

    def __rpow__(self, other):
        o = _coerce(other)
        if o is NotImplemented:
            return o
        return o**self

    def __abs__(self):
        if self.lo >= 0.0:
            return self
        if self.hi <= 0.0:
            return -self
        return Interval(0.0, max(-self.lo, self.hi))

    absolute = __abs__

    def square(self):
        return self._even_power(2)

    def conjugate(self):
        return self

    # ------------------------------------------------ elementary functions
    def _monotone(self, fn, increasing=True):
        try:
            a, b = fn(self.lo), fn(self.hi)
        except (OverflowError, ValueError):
            raise IntervalError(f"{fn.__name__} overflows or leaves its domain on [{self.lo}, {self.hi}]") from None
        if not increasing:
            a, b = b, a
        return Interval(_down(a, LIBM_ULPS), _up(b, LIBM_ULPS))

    def sqrt(self):
        if self.lo < 0.0:
            raise IntervalError("sqrt of an interval reaching below 0")
        return Interval(max(0.0, _down(math.sqrt(self.lo))), _up(math.sqrt(self.hi)))

    def exp(self):
        return self._monotone(math.exp)

    def log(self):
        if self.lo <= 0.0:
            raise IntervalError("log of an interval reaching 0 or below")
        return self._monotone(math.log)

    def log10(self):
        if self.lo <= 0.0:
            raise IntervalError("log10 of an interval reaching 0 or below")
        return self._monotone(math.log10)

    def arctan(self):
        return self._monotone(math.atan)

    def tanh(self):
        return self._monotone(math.tanh)

    def sinh(self):
        return self._monotone(math.sinh)

    def cosh(self):
        lo = 1.0 if self.lo <= 0.0 <= self.hi else math.cosh(min(abs(self.lo), abs(self.hi)))
        return Interval(max(1.0, _down(lo, LIBM_ULPS)), _up(math.cosh(max(abs(self.lo), abs(self.hi))), LIBM_ULPS))

    def expm1(self):
        return self._monotone(math.expm1)

    def log1p(self):
        if self.lo <= -1.0:
            raise IntervalError("log1p of an interval reaching -1 or below")
        return self._monotone(math.log1p)

    def log2(self):
        if self.lo <= 0.0:
            raise IntervalError("log2 of an interval reaching 0 or below")
        return self._monotone(math.log2)

    def arcsinh(self):
        return self._monotone(math.asinh)

    def arcsin(self):
        if self.lo < -1.0 or self.hi > 1.0:
            raise IntervalError("arcsin outside [-1, 1]")
        return self._monotone(math.asin)

    def arccos(self):
        if self.lo < -1.0 or self.hi > 1.0:
            raise IntervalError("arccos outside [-1, 1]")
        return self._monotone(math.acos, increasing=False)

    def _has_point(self, offset, period):
        """Is some ``offset + k period`` (k integer) in the interval (with slack)?"""
        k = math.ceil((self.lo - offset) / period - _SLACK)
        return offset + k * period <= self.hi + _SLACK * max(1.0, abs(self.hi))

    def _trig(self, fn, max_at, min_at):
        if self.hi - self.lo >= 2 * _PI:
            return Interval(-1.0, 1.0)
        a, b = fn(self.lo), fn(self.hi)
        lo = _down(min(a, b), LIBM_ULPS)
        hi = _up(max(a, b), LIBM_ULPS)
        if self._has_point(max_at, 2 * _PI):
            hi = 1.0
        if self._has_point(min_at, 2 * _PI):
            lo = -1.0
        return Interval(max(-1.0, lo), min(1.0, hi))

    def sin(self):
        return self._trig(math.sin, 0.5 * _PI, -0.5 * _PI)

    def cos(self):
        return self._trig(math.cos, 0.0, _PI)

    def tan(self):
        if self.hi - self.lo >= _PI or self._has_point(0.5 * _PI, _PI):
            raise IntervalError("tan over an interval containing a pole")
        return self._monotone(math.tan)

    def arctan2(self, other):  # pragma: no cover - rarely used in plant code
        raise IntervalError("arctan2 is not supported on intervals")


def bounds_of(x):
    """``(lo, hi)`` of an Interval or a real number (a float is a point)."""
    if isinstance(x, Interval):
        return x.lo, x.hi
    if isinstance(x, (float, int, np.bool_)) or isinstance(x, numbers.Real):
        v = float(x)
        if not math.isfinite(v):
            raise IntervalError("non-finite value")
        return v, v
    raise IntervalError(f"cannot read a range from {type(x).__name__}")


_lo_hi = np.frompyfunc(bounds_of, 1, 2)
_make = np.frompyfunc(Interval, 2, 1)


def array_bounds(arr):
    """Element-wise ``(lo, hi)`` float arrays of an object array of Intervals/numbers."""
    arr = np.asarray(arr)
    if arr.dtype != object:
        f = arr.astype(float)
        if not np.isfinite(f).all():
            raise IntervalError("non-finite value")
        return f, f.copy()
    lo, hi = _lo_hi(arr)
    return lo.astype(float), hi.astype(float)


def interval_array(lo, hi):
    """Object array of Intervals from equally shaped ``lo`` and ``hi``."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    if lo.shape != hi.shape:
        raise InputError(f"interval_array: lo has shape {lo.shape}, hi {hi.shape}")
    return np.asarray(_make(lo, hi), dtype=object)


__all__ = ["Interval", "IntervalError", "array_bounds", "interval_array", "bounds_of", "LIBM_ULPS"]
