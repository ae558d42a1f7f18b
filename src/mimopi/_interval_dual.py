"""Forward-mode differentiation on intervals: enclosures of a plant's Jacobians from the code of ``f`` alone.

A :class:`Dual` carries an :class:`~mimopi._interval.Interval` value and one interval per partial
derivative; object arrays of them pass through the same numpy code as intervals do. Evaluating ``f``
on duals whose values are a sub-box and whose derivatives are the unit vectors encloses, entry by
entry, every value of ``J_e`` and ``J_u`` on that sub-box (the chain rule, with each factor enclosed).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ._interval import Interval, IntervalError, bounds_of


def _scaled(c, g):
    """``c * g`` for an Interval ``c`` and a derivative tuple (None entries are exact zeros)."""
    return tuple(None if x is None else c * x for x in g)


def _summed(g, h):
    return tuple(b if a is None else a if b is None else a + b for a, b in zip(g, h))


def _negated(g):
    return tuple(None if x is None else -x for x in g)


class Dual:
    """An interval value and the intervals of its partial derivatives (``None`` for an exact zero)."""

    __slots__ = ("v", "g")

    def __init__(self, v, g):
        self.v = v
        self.g = g

    @classmethod
    def variable(cls, lo, hi, index, size):
        """The ``index``-th of ``size`` variables, ranging over ``[lo, hi]``."""
        return cls(Interval(lo, hi), tuple(Interval(1.0) if i == index else None for i in range(size)))

    def _lift(self, other):
        if isinstance(other, Dual):
            return other
        if isinstance(other, Interval):
            return Dual(other, (None,) * len(self.g))
        if isinstance(other, (float, int, np.bool_)) or isinstance(other, numbers.Real):
            v = float(other)
            if not math.isfinite(v):
                raise IntervalError("non-finite constant")
            return Dual(Interval(v), (None,) * len(self.g))
        return NotImplemented

    def _chain(self, value, slope):
        """``phi(self)`` from ``value = phi(v)`` and ``slope`` enclosing ``phi'`` over ``v``."""
        return Dual(value, _scaled(slope, self.g))

    def __repr__(self):
        return f"Dual({self.v!r}, {self.g!r})"

    # -------------------------------------------------------------- comparisons (on the values)
    def _undecidable(self, *args):
        raise IntervalError("conversion of an interval is undecidable")

    __bool__ = __float__ = __int__ = __index__ = _undecidable
    __hash__ = None

    def __lt__(self, other):
        return self.v < _value(other)

    def __le__(self, other):
        return self.v <= _value(other)

    def __gt__(self, other):
        return self.v > _value(other)

    def __ge__(self, other):
        return self.v >= _value(other)

    def __eq__(self, other):  # pragma: no cover - only to keep numpy from guessing
        self._undecidable()

    # -------------------------------------------------------------- arithmetic
    def __pos__(self):
        return self

    def __neg__(self):
        return Dual(-self.v, _negated(self.g))

    def __add__(self, other):
        o = self._lift(other)
        if o is NotImplemented:
            return o
        return Dual(self.v + o.v, _summed(self.g, o.g))

    __radd__ = __add__

    def __sub__(self, other):
        o = self._lift(other)
        if o is NotImplemented:
            return o
        return Dual(self.v - o.v, _summed(self.g, _negated(o.g)))

    def __rsub__(self, other):
        o = self._lift(other)
        if o is NotImplemented:
            return o
        return o - self

    def __mul__(self, other):
        if other is self:
            return self.square()
        o = self._lift(other)
        if o is NotImplemented:
            return o
        return Dual(self.v * o.v, _summed(_scaled(o.v, self.g), _scaled(self.v, o.g)))

    __rmul__ = __mul__

    def reciprocal(self):
        r = self.v.reciprocal()
        return self._chain(r, -(r * r))

    def __truediv__(self, other):
        o = self._lift(other)
        if o is NotImplemented:
            return o
        return self * o.reciprocal()

    def __rtruediv__(self, other):
        o = self._lift(other)
        if o is NotImplemented:
            return o
        return o * self.reciprocal()

    def square(self):
        return self._chain(self.v.square(), 2.0 * self.v)

    def __pow__(self, other):
        if isinstance(other, (Dual, Interval)):
            o = self._lift(other)
            return (o * self.log()).exp()
        if not isinstance(other, numbers.Real):
            return NotImplemented
        y = float(other)
        if y == 0.0:
            return self._lift(1.0)
        if y == 1.0:
            return self
        if y == 2.0:
            return self.square()
        return self._chain(self.v**y, y * self.v ** (y - 1.0))

    def __rpow__(self, other):
        o = self._lift(other)
        if o is NotImplemented:
            return o
        return o**self

    def __abs__(self):
        if self.v.lo >= 0.0:
            return self
        if self.v.hi <= 0.0:
            return -self
        # |x| on an interval around 0: every derivative that exists is +-1 times x's.
        return self._chain(abs(self.v), Interval(-1.0, 1.0))

    absolute = __abs__

    def conjugate(self):
        return self

    # -------------------------------------------------------------- elementary functions
    def sqrt(self):
        r = self.v.sqrt()
        return self._chain(r, 0.5 * r.reciprocal())

    def cbrt(self):  # pragma: no cover - numpy has no object loop for cbrt
        raise IntervalError("cbrt is not supported on intervals")

    def exp(self):
        r = self.v.exp()
        return self._chain(r, r)

    def expm1(self):
        return self._chain(self.v.expm1(), self.v.exp())

    def log(self):
        return self._chain(self.v.log(), self.v.reciprocal())

    def log1p(self):
        return self._chain(self.v.log1p(), (1.0 + self.v).reciprocal())

    def log10(self):
        return self._chain(self.v.log10(), self.v.reciprocal() * (1.0 / math.log(10.0)))

    def log2(self):
        return self._chain(self.v.log2(), self.v.reciprocal() * (1.0 / math.log(2.0)))

    def sin(self):
        return self._chain(self.v.sin(), self.v.cos())

    def cos(self):
        return self._chain(self.v.cos(), -self.v.sin())

    def tan(self):
        t = self.v.tan()
        return self._chain(t, 1.0 + t.square())

    def arctan(self):
        return self._chain(self.v.arctan(), (1.0 + self.v.square()).reciprocal())

    def arcsin(self):
        return self._chain(self.v.arcsin(), (1.0 - self.v.square()).sqrt().reciprocal())

    def arccos(self):
        return self._chain(self.v.arccos(), -(1.0 - self.v.square()).sqrt().reciprocal())

    def tanh(self):
        t = self.v.tanh()
        # 1 - tanh^2 lies in (0, 1]: intersecting keeps the rounding of t from leaving that range.
        d = 1.0 - t.square()
        return self._chain(t, Interval(max(0.0, d.lo), min(1.0, d.hi)))

    def sinh(self):
        return self._chain(self.v.sinh(), self.v.cosh())

    def cosh(self):
        return self._chain(self.v.cosh(), self.v.sinh())

    def arcsinh(self):
        return self._chain(self.v.arcsinh(), (1.0 + self.v.square()).sqrt().reciprocal())

    def arctan2(self, other):  # pragma: no cover - rarely used in plant code
        raise IntervalError("arctan2 is not supported on intervals")


def _value(x):
    return x.v if isinstance(x, Dual) else x


def dual_inputs(lo, hi):
    """Object array (N, d) of :class:`Dual`: column j ranges over ``[lo[:, j], hi[:, j]]``, d(column j)/dx_j = 1."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    N, d = lo.shape
    out = np.empty((N, d), dtype=object)
    for j in range(d):
        for i in range(N):
            out[i, j] = Dual.variable(lo[i, j], hi[i, j], j, d)
    return out


def _parts(x, d):
    """``(lo, hi)`` of the value and of each of the ``d`` partial derivatives of one output element."""
    if isinstance(x, Dual):
        vlo, vhi = bounds_of(x.v)
        g = [(0.0, 0.0) if gi is None else bounds_of(gi) for gi in x.g]
        return (vlo, vhi), g
    v = bounds_of(x)  # a number: a constant output, derivative zero
    return v, [(0.0, 0.0)] * d


def dual_bounds(out, d):
    """Enclosures of an object array of duals (or numbers): ``(v_lo, v_hi, g_lo, g_hi)``, g with a trailing axis d."""
    out = np.asarray(out, dtype=object)
    flat = out.reshape(-1)
    v_lo, v_hi = np.empty(flat.size), np.empty(flat.size)
    g_lo, g_hi = np.empty((flat.size, d)), np.empty((flat.size, d))
    for i, x in enumerate(flat):
        (v_lo[i], v_hi[i]), g = _parts(x, d)
        g_lo[i], g_hi[i] = zip(*g) if g else ((), ())
    shape = out.shape
    return v_lo.reshape(shape), v_hi.reshape(shape), g_lo.reshape(shape + (d,)), g_hi.reshape(shape + (d,))


__all__ = ["Dual", "dual_inputs", "dual_bounds"]
