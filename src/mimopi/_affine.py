"""Outward-rounded affine arithmetic that runs through ordinary numpy plant code, on many boxes at once.

An :class:`Affine` holds, for each of B boxes, the form ``x = c + sum_s x_s eps_s + r eps*`` with
noise symbols ``eps_s`` in ``[-1, 1]`` shared by every quantity computed from them (a box axis, or the
error of one nonlinear operation) and ``r >= 0`` an independent error (rounding). Quantities computed
from the same symbols keep their correlation, unlike intervals (Comba and Stolfi 1993; Stolfi and de
Figueiredo 1997). The plant's code sees one point (arrays of shape (1, n)) whose entries are Affine:
each operation then runs on all B boxes in numpy. A comparison or ``float()`` raises
:class:`~mimopi._interval.IntervalError`, as for intervals. docs/levels.md explains where it is used.
"""

from __future__ import annotations

import itertools
import math
import numbers

import numpy as np

from ._interval import IntervalError

#: Assumed accuracy (in ulps) of numpy's vectorised transcendental functions; results are widened by this much.
NUMPY_ULPS = 4

_EPS = 2.0**-52
#: The plain range replaces the Taylor form only where the latter is this many times wider: the Taylor form keeps
#: the correlation with the inputs' symbols, which later combinations (a parameter, a residual) cancel.
PLAIN_FACTOR = 2.0
_TINY = 2.0**-1074
_symbols = itertools.count()


def new_symbol():
    """A noise symbol no other quantity uses yet."""
    return next(_symbols)


# ----------------------------------------------------------------- rounding
def _up(x, k=1):
    for _ in range(k):
        x = np.nextafter(x, np.inf)
    return x


def _down(x, k=1):
    for _ in range(k):
        x = np.nextafter(x, -np.inf)
    return x


def _err(z):
    """Bound of the rounding error of one IEEE operation whose results are ``z`` (relative eps, plus underflow)."""
    return _EPS * np.abs(z) + _TINY


def _total(parts):
    """Arrays not below the exact sum of the nonnegative arrays ``parts``."""
    s = parts[0]
    for p in parts[1:]:
        s = s + p
    return s * (1.0 + (len(parts) + 1) * _EPS) + len(parts) * _TINY


def _real(x):
    if isinstance(x, (float, int, np.bool_)) or isinstance(x, numbers.Real):
        v = float(x)
        if not math.isfinite(v):
            raise IntervalError("non-finite constant")
        return v
    return None


# ------------------------------------------------- intervals on B boxes at once
class _Range:
    """Enclosures ``[lo, hi]`` (arrays of B) with outward-rounded arithmetic: the helper of :func:`_taylor`."""

    __slots__ = ("lo", "hi")

    def __init__(self, lo, hi):
        if not np.all(lo <= hi):  # also catches NaN
            raise IntervalError("invalid range")
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise IntervalError("unbounded range")
        self.lo, self.hi = lo, hi

    @classmethod
    def point(cls, c):
        return cls(c, c)

    def __add__(self, o):
        if isinstance(o, _Range):
            return _Range(_down(self.lo + o.lo), _up(self.hi + o.hi))
        return _Range(_down(self.lo + o), _up(self.hi + o))

    __radd__ = __add__

    def __neg__(self):
        return _Range(-self.hi, -self.lo)

    def __rsub__(self, a):
        return (-self) + a

    def __mul__(self, o):
        if not isinstance(o, _Range):
            lo, hi = (self.lo * o, self.hi * o) if o >= 0 else (self.hi * o, self.lo * o)
            return _Range(_down(lo), _up(hi))
        p = np.stack([self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi])
        return _Range(_down(p.min(axis=0)), _up(p.max(axis=0)))

    __rmul__ = __mul__

    def square(self):
        a, b = np.abs(self.lo), np.abs(self.hi)
        low = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(a, b))
        return _Range(np.maximum(0.0, _down(low * low)), _up(np.maximum(a, b) ** 2))

    def monotone(self, fn, ulps=NUMPY_ULPS):
        """``fn`` over the range, for ``fn`` monotone on it (either direction)."""
        with np.errstate(all="ignore"):
            a, b = fn(self.lo), fn(self.hi)
        return _Range(_down(np.minimum(a, b), ulps), _up(np.maximum(a, b), ulps))

    def even(self, fn, ulps=NUMPY_ULPS):
        """``fn`` over the range, for ``fn`` even and increasing in ``|x|``."""
        a, b = np.abs(self.lo), np.abs(self.hi)
        low = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(a, b))
        return _Range(low, np.maximum(a, b)).monotone(fn, ulps)

    def positive(self):
        if not np.all(self.lo > 0):
            raise IntervalError("a positive quantity (under a root, logarithm or power) reaches 0 or below")
        return self

    def sign_definite(self):
        if np.any((self.lo <= 0) & (self.hi >= 0)):
            raise IntervalError("division by a range containing 0")
        return self

    def within_unit(self):
        if np.any(self.lo < -1.0) or np.any(self.hi > 1.0):
            raise IntervalError("arcsin/arccos outside [-1, 1]")
        return self

    def power(self, p):
        """``x^p``: integer ``p`` on any range (nonzero where ``p < 0``), real ``p`` on a positive one."""
        if p == int(p):
            k = int(p)
            if k < 0:  # no 0 in the range: monotone on it
                return self.sign_definite().monotone(lambda x: x**k, NUMPY_ULPS + 2)
            if k % 2 == 0:
                return self.even(lambda x: x**k, NUMPY_ULPS + 2)
            return self.monotone(lambda x: x**k, NUMPY_ULPS + 2)
        return self.positive().monotone(lambda x: x**p)

    def trig(self, fn, max_at, min_at):
        """``sin`` or ``cos`` (``fn``, with its maxima at ``max_at + 2 k pi`` and minima at ``min_at + 2 k pi``)."""
        out = self.monotone(fn)
        lo, hi = np.maximum(-1.0, out.lo), np.minimum(1.0, out.hi)
        slack = 1e-12  # pi is not a float: including an extremum that is not there only widens
        for at, is_max in ((max_at, True), (min_at, False)):
            k = np.ceil((self.lo - at) / (2 * np.pi) - slack)
            has = at + k * 2 * np.pi <= self.hi + slack * np.maximum(1.0, np.abs(self.hi))
            if is_max:
                hi = np.where(has, 1.0, hi)
            else:
                lo = np.where(has, -1.0, lo)
        full = self.hi - self.lo >= 2 * np.pi
        return _Range(np.where(full, -1.0, lo), np.where(full, 1.0, hi))

    def sin(self):
        return self.trig(np.sin, 0.5 * np.pi, -0.5 * np.pi)

    def cos(self):
        return self.trig(np.cos, 0.0, np.pi)

    def tan(self):
        k = np.ceil((self.lo - 0.5 * np.pi) / np.pi - 1e-12)
        if np.any(self.hi - self.lo >= np.pi) or np.any(0.5 * np.pi + k * np.pi <= self.hi + 1e-12):
            raise IntervalError("tan over a range containing a pole")
        return self.monotone(np.tan)


# ------------------------------------------------------------- affine forms
class Affine:
    """Affine forms of one quantity on B boxes: ``c + sum_s terms[s] eps_s + r eps*``, outward-rounded.

    Parameters
    ----------
    c : ndarray (B,)
        Central values.
    terms : dict {int: ndarray (B,)}
        Coefficients of the shared noise symbols.
    r : ndarray (B,)
        Independent error radii, ``>= 0``.
    """

    __slots__ = ("c", "terms", "r", "known")
    __array_priority__ = 1000

    def __init__(self, c, terms, r, known=None):
        # ``known``: an enclosure (lo, hi) found otherwise (the plain range of the last nonlinear step), or None.
        self.c, self.terms, self.r, self.known = c, terms, r, known

    @classmethod
    def of_range(cls, lo, hi):
        """The quantity ranging over ``[lo[b], hi[b]]`` on box b, with a new symbol of its own (a box axis)."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        if not np.all(lo <= hi) or not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise IntervalError("invalid range")
        c = 0.5 * lo + 0.5 * hi
        rad = _up(np.maximum(hi - c, c - lo))
        return cls(c, {new_symbol(): rad}, np.zeros_like(c))

    def __repr__(self):
        return f"Affine(B={self.c.shape[0]}, {len(self.terms)} symbols)"

    @property
    def radius(self):
        """Bounds of ``|x - c|`` (B,)."""
        return _total([np.abs(v) for v in self.terms.values()] + [self.r])

    def range(self):
        """``(lo, hi)`` (arrays of B): every value of the quantity on box b lies in ``[lo[b], hi[b]]``.

        The form's own range, intersected with the plain range of the last nonlinear step where that is known.
        """
        rad = self.radius
        lo, hi = _down(self.c - rad), _up(self.c + rad)
        if self.known is not None:
            lo, hi = np.maximum(lo, self.known[0]), np.minimum(hi, self.known[1])
        return lo, hi

    def _range(self):
        return _Range(*self.range())

    def _undecidable(self, *args):
        raise IntervalError("comparison or conversion of an affine form is undecidable")

    __lt__ = __le__ = __gt__ = __ge__ = _undecidable
    __bool__ = __float__ = __int__ = __index__ = _undecidable

    def __eq__(self, other):  # pragma: no cover - only to keep numpy from guessing
        self._undecidable()

    __hash__ = None

    # ------------------------------------------------------------ arithmetic
    def __pos__(self):
        return self

    def __neg__(self):
        known = None if self.known is None else (-self.known[1], -self.known[0])
        return Affine(-self.c, {s: -v for s, v in self.terms.items()}, self.r, known)

    def _known_map(self, op):
        """The known enclosure through an outward-rounded operation on :class:`_Range` (None stays None)."""
        if self.known is None:
            return None
        out = op(_Range(*self.known))
        return out.lo, out.hi

    def _combine(self, other, sign):
        b = _real(other)
        if b is not None:
            c = self.c + sign * b
            return Affine(c, dict(self.terms), _total([self.r, _err(c)]), self._known_map(lambda X: X + sign * b))
        if not isinstance(other, Affine):
            return NotImplemented
        c = self.c + sign * other.c
        errs = [self.r, other.r, _err(c)]
        terms = dict(self.terms)
        for s, v in other.terms.items():
            w = terms.get(s)
            if w is None:
                terms[s] = sign * v
            else:
                z = w + sign * v
                errs.append(_err(z))
                terms[s] = z
        return Affine(c, terms, _total(errs))

    def __add__(self, other):
        return self._combine(other, 1.0)

    __radd__ = __add__

    def __sub__(self, other):
        return self._combine(other, -1.0)

    def __rsub__(self, other):
        out = self._combine(other, -1.0)
        return out if out is NotImplemented else -out

    def _scale(self, a):
        c = a * self.c
        terms, errs = {}, [abs(a) * self.r, _err(c)]
        for s, v in self.terms.items():
            z = a * v
            terms[s] = z
            errs.append(_err(z))
        return Affine(c, terms, _total(errs), self._known_map(lambda X: X * a))

    def __mul__(self, other):
        if other is self:
            return self.square()
        a = _real(other)
        if a is not None:
            return self._scale(a)
        if not isinstance(other, Affine):
            return NotImplemented
        x, y = self, other
        c = x.c * y.c
        errs = [_err(c), np.abs(x.c) * y.r, np.abs(y.c) * x.r]
        terms = {}
        for s in x.terms.keys() | y.terms.keys():
            p = x.c * y.terms[s] if s in y.terms else 0.0
            q = y.c * x.terms[s] if s in x.terms else 0.0
            z = p + q
            errs.extend((_err(p), _err(q), _err(z)))
            terms[s] = z
        # (x - c_x)(y - c_y) lies in [-Rx Ry, Rx Ry]: a new symbol, shared by whatever uses the product.
        terms[new_symbol()] = _up(x.radius * y.radius)
        return Affine(c, terms, _total(errs))

    __rmul__ = __mul__

    def __truediv__(self, other):
        a = _real(other)
        if a is not None:
            if a == 0.0:
                raise IntervalError("division by zero")
            inv = 1.0 / a
            out = self._scale(inv)
            out.r = _total([out.r, (np.abs(self.c) + self.radius) * _err(inv)])
            out.known = self._known_map(lambda X: _widen(X * inv, inv))  # 1/a is rounded
            return out
        if not isinstance(other, Affine):
            return NotImplemented
        return self * other.reciprocal()

    def __rtruediv__(self, other):
        a = _real(other)
        if a is None:
            return NotImplemented
        return self.reciprocal() if a == 1.0 else self.reciprocal()._scale(a)

    def __pow__(self, other):
        if isinstance(other, Affine):
            return (other * self.log()).exp()
        y = _real(other)
        if y is None:
            return NotImplemented
        if y == int(y) and abs(y) <= 64:
            if y == 0:
                return Affine(np.ones_like(self.c), {}, np.zeros_like(self.c))
            if y == 1:
                return self
        return _taylor(
            self, lambda X: X.power(y), lambda X: y * X.power(y - 1), lambda X: (y * (y - 1)) * X.power(y - 2)
        )

    def __rpow__(self, other):
        a = _real(other)
        if a is None or a <= 0:
            raise IntervalError("power of a non-positive base to an affine exponent")
        ln = math.log(a)
        return (self * Affine(np.full_like(self.c, ln), {}, np.full_like(self.c, _EPS * abs(ln) * 2))).exp()

    def __abs__(self):
        lo, hi = self.range()
        if np.all(lo >= 0.0):
            return self
        if np.all(hi <= 0.0):
            return -self
        return _interval_form(_Range(lo, hi).even(np.abs, 0))

    absolute = __abs__

    def conjugate(self):
        return self

    def square(self):
        # (c + d)^2 = c^2 + 2 c d + d^2 with d^2 in [0, R^2]: exact but for that one new symbol.
        return _taylor(self, _Range.square, lambda X: 2.0 * X, lambda X: _Range.point(np.full_like(X.lo, 2.0)))

    def reciprocal(self):
        return _taylor(
            self,
            lambda X: X.sign_definite().power(-1),
            lambda X: -1.0 * X.sign_definite().power(-2),
            lambda X: 2.0 * X.sign_definite().power(-3),
        )

    # ------------------------------------------------ elementary functions
    def sqrt(self):
        def value(X):
            if not np.all(X.lo >= 0):
                raise IntervalError("sqrt of a range reaching below 0")
            return X.monotone(np.sqrt, 1)

        return _taylor(self, value, lambda X: 0.5 * X.power(-0.5), lambda X: -0.25 * X.power(-1.5))

    def exp(self):
        def e(X):
            out = X.monotone(np.exp)
            if not np.isfinite(out.hi).all():
                raise IntervalError("exp overflow")
            return out

        return _taylor(self, e, e, e)

    def log(self):
        return _taylor(
            self, lambda X: X.positive().monotone(np.log), lambda X: X.power(-1), lambda X: -1.0 * X.power(-2)
        )

    def log10(self):
        k = 1.0 / math.log(10.0) * (1 + 4 * _EPS)  # widened: 1/ln 10 is not a float
        return _taylor(
            self,
            lambda X: X.positive().monotone(np.log10),
            lambda X: _widen(k * X.power(-1), k),
            lambda X: _widen(-k * X.power(-2), k),
        )

    def sin(self):
        return _taylor(self, _Range.sin, _Range.cos, lambda X: -X.sin())

    def cos(self):
        return _taylor(self, _Range.cos, lambda X: -X.sin(), lambda X: -X.cos())

    def tan(self):
        return _taylor(
            self,
            _Range.tan,
            lambda X: 1.0 + X.tan().square(),
            lambda X: 2.0 * (X.tan() * (1.0 + X.tan().square())),
        )

    def tanh(self):
        def d1(X):
            return 1.0 - X.monotone(np.tanh).square()

        return _taylor(self, lambda X: X.monotone(np.tanh), d1, lambda X: -2.0 * (X.monotone(np.tanh) * d1(X)))

    def arctan(self):
        def d1(X):
            return (1.0 + X.square()).power(-1)

        return _taylor(self, lambda X: X.monotone(np.arctan), d1, lambda X: -2.0 * (X * d1(X).square()))

    def sinh(self):
        return _taylor(self, lambda X: X.monotone(np.sinh), lambda X: X.even(np.cosh), lambda X: X.monotone(np.sinh))

    def cosh(self):
        return _taylor(self, lambda X: X.even(np.cosh), lambda X: X.monotone(np.sinh), lambda X: X.even(np.cosh))

    def arcsin(self):
        return _taylor(
            self,
            lambda X: X.within_unit().monotone(np.arcsin),
            lambda X: (1.0 - X.square()).power(-0.5),
            lambda X: X * (1.0 - X.square()).power(-1.5),
        )

    def arccos(self):
        return _taylor(
            self,
            lambda X: X.within_unit().monotone(np.arccos),
            lambda X: -1.0 * (1.0 - X.square()).power(-0.5),
            lambda X: -1.0 * (X * (1.0 - X.square()).power(-1.5)),
        )

    def arctan2(self, other):  # pragma: no cover - rarely used in plant code
        raise IntervalError("arctan2 is not supported on affine forms")


def _widen(X, k):
    """``X`` widened by the relative rounding of the constant factor ``k`` it was multiplied by."""
    pad = 4 * _EPS * np.maximum(np.abs(X.lo), np.abs(X.hi)) + _TINY
    return _Range(_down(X.lo - pad), _up(X.hi + pad))


def _interval_form(X):
    """The ranges ``X`` as affine forms of one new symbol (no correlation is kept)."""
    c = 0.5 * X.lo + 0.5 * X.hi
    rad = _up(np.maximum(X.hi - c, c - X.lo))
    return Affine(c, {new_symbol(): rad}, np.zeros_like(c))


def _taylor(x, f, d1, d2):
    """``f(x)`` by the first-order Taylor form with a Lagrange remainder, outward-rounded, per box.

    ``f(x) = f(c) + alpha (x - c) + (f'(c) - alpha)(x - c) + f''(xi) (x - c)^2 / 2`` with ``alpha``
    the midpoint of an enclosure of ``f'(c)`` and ``xi`` in the range ``X`` of ``x``: the remainder lies
    in ``f''(X) [0, R^2] / 2`` (``R`` the radius of ``x``), a new symbol. ``f``, ``d1``, ``d2`` map a
    :class:`_Range` to enclosures of ``f``, ``f'``, ``f''`` (raising :class:`IntervalError` outside the
    domain). On the boxes where the plain range ``f(X)`` is narrower, the result is that range on a
    new symbol of its own.
    """
    R = x.radius
    X = _Range(_down(x.c - R), _up(x.c + R))  # holds the centre too: the remainder's xi lies between c and x
    FX = f(_Range(*x.range()))  # the tighter known enclosure, for the plain range
    C = _Range.point(x.c)
    fc, g, h = f(C), d1(C), d2(X)
    alpha = 0.5 * g.lo + 0.5 * g.hi
    R2 = _up(R * R)
    lo_rem = _down(0.5 * np.minimum(0.0, h.lo) * R2, 2)
    hi_rem = _up(0.5 * np.maximum(0.0, h.hi) * R2, 2)
    shift = 0.5 * lo_rem + 0.5 * hi_rem
    half = _up(_up(hi_rem - shift) + _err(shift))
    c = 0.5 * fc.lo + 0.5 * fc.hi
    c2 = c + shift
    slope_err = _up(np.maximum(g.hi - alpha, alpha - g.lo) * R)
    errs = [_up(0.5 * (fc.hi - fc.lo)) + _err(c), _err(c2), slope_err, np.abs(alpha) * x.r]
    terms = {}
    for s, v in x.terms.items():
        z = alpha * v
        terms[s] = z
        errs.append(_err(z))
    new = new_symbol()
    terms[new] = half
    r = _total(errs)
    # Where the plain range is narrower (a wide box, a flat function), take it instead.
    plain = _up(0.5 * (FX.hi - FX.lo))
    taylor_radius = _total([np.abs(v) for v in terms.values()] + [r])
    use_plain = plain * PLAIN_FACTOR < taylor_radius
    if use_plain.any():
        keep = ~use_plain
        c2 = np.where(use_plain, 0.5 * FX.lo + 0.5 * FX.hi, c2)
        terms = {s: np.where(keep, v, 0.0) for s, v in terms.items()}
        terms[new] = np.where(use_plain, _up(plain + _err(c2)), half)
        r = np.where(use_plain, 0.0, r)
    return Affine(c2, terms, r, known=(FX.lo, FX.hi))


def affine_boxes(lo, hi):
    """The axes of B boxes as affine forms: an object array (1, d) of :class:`Affine`, one new symbol per axis.

    ``lo``, ``hi`` are (B, d); an axis with ``lo == hi`` on every box, at one value, is that float.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    out = np.empty((1, lo.shape[1]), dtype=object)
    for j in range(lo.shape[1]):
        a, b = lo[:, j], hi[:, j]
        out[0, j] = float(a[0]) if np.all(a == b) and np.all(a == a[0]) else Affine.of_range(a, b)
    return out


def affine_parts(x, B):
    """``(c, terms, r)`` of an :class:`Affine` or of a real number (B copies of a point: no terms, ``r = 0``)."""
    if isinstance(x, Affine):
        return x.c, x.terms, x.r
    v = _real(x)
    if v is None:
        raise IntervalError(f"cannot read an affine form from {type(x).__name__}")
    return np.full(B, v), {}, np.zeros(B)


__all__ = ["Affine", "affine_boxes", "affine_parts", "new_symbol", "NUMPY_ULPS"]
