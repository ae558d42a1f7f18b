"""What every figure shares: pyplot on headless machines, labels, colour scales, saving."""

from __future__ import annotations

import operator
import os
import re

import numpy as np

from .._io import atomic_savefig
from ..exceptions import InputError, InputTypeError


def pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg",) and not has_display():
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def has_display():
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.environ.get("MPLBACKEND"))


def axis_label(name, unit):
    r"""An axis label: the state's name as mathtext when it is a known symbol, and its unit in brackets.

    Parameters
    ----------
    name : str
        A state's name (``"e_chi"``, ``"phi"``, ``"e1"``).
    unit : str
        Its unit; empty or ``"-"`` for none.

    Returns
    -------
    str

    Examples
    --------
    >>> import mimopi as mp
    >>> print(mp.plots.axis_label("e_chi", "rad"), "|", mp.plots.axis_label("e1", ""))
    $e_\chi$ [rad] | e1
    """
    pretty = {"e_chi": r"$e_\chi$", "e_gamma": r"$e_\gamma$", "phi": r"$\phi$", "n_z": r"$n_z$"}.get(name, name)
    return f"{pretty} [{unit}]" if unit and unit != "-" else pretty


def field_norm(values, vmin=None, vmax=None):
    """A diverging norm centred on 0 (negative = dissipative = blue, 0 = white).

    The colour range is ``[vmin, vmax]`` (default: the finite values' range). When
    that range has one sign the norm is symmetric about 0, so the colours still
    say which side of 0 a value is on (a one-sided ``Normalize`` would paint the
    least dissipative value of an all-negative field red); :func:`plot_field`
    then shows only ``[vmin, vmax]`` on the colour bar.

    Parameters
    ----------
    values : array_like
        The field's values (NaN and inf are ignored).
    vmin, vmax : float, optional
        The colour range's ends; default the finite values' minimum and maximum.

    Returns
    -------
    matplotlib.colors.Normalize
        A ``TwoSlopeNorm`` centred on 0 when the range crosses 0, else a
        ``Normalize`` symmetric about 0.

    Examples
    --------
    >>> import mimopi as mp
    >>> norm = mp.plots.field_norm([-2.0, 1.0])
    >>> type(norm).__name__, norm.vmin, norm.vcenter, norm.vmax
    ('TwoSlopeNorm', -2.0, 0.0, 1.0)
    >>> norm = mp.plots.field_norm([-2.0, -1.0])
    >>> type(norm).__name__, norm.vmin, norm.vmax
    ('Normalize', -2.0, 2.0)
    """
    from matplotlib.colors import Normalize, TwoSlopeNorm

    lo, hi = color_range(values, vmin, vmax)
    if lo < 0 < hi:
        return TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)
    half = max(abs(lo), abs(hi)) or 1.0
    return Normalize(vmin=-half, vmax=half)


def color_range(values, vmin, vmax):
    finite = np.asarray(values)[np.isfinite(values)]
    lo = float(finite.min()) if vmin is None else float(vmin)
    hi = float(finite.max()) if vmax is None else float(vmax)
    return lo, hi


def field_slice(field, dims):
    """``(dx, dy, Z)``: the 2-d slice of the field shown on axes (x, y), rows = y (other axes at index 0)."""
    dx, dy = dims
    idx = tuple(slice(None) if i in (dx, dy) else 0 for i in range(len(field.axes)))
    Z = field.values[idx]
    return dx, dy, (Z if dx > dy else Z.T)


def crosses_zero(Z):
    return bool(np.nanmin(Z) < 0 < np.nanmax(Z))


def legend_with_zero_line(ax, Z, extra=(), show=True, **kwargs):
    """The axes' legend, led by a proxy for the contour ``L_K(e) = 0`` when the slice ``Z`` crosses zero,
    or by a note that it does not (a reader looking for the zero line should not have to guess)."""
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    if show and crosses_zero(Z):
        handles = [Line2D([], [], color="k", ls="--", lw=1.4)] + handles
        labels = [r"zero line $\mathcal{L}_K(e)=0$"] + labels
    elif show:
        sign = "<" if np.nanmax(Z) < 0 else ">"
        handles = [Line2D([], [], ls="none")] + handles
        labels = [rf"no zero line: $\mathcal{{L}}_K(e) {sign} 0$ on the whole slice"] + labels
    for handle, label in extra:
        handles.append(handle)
        labels.append(label)
    if handles:
        ax.legend(handles, labels, **kwargs)


def check_dims(dims, n_axes):
    """``dims`` as a tuple of one or two distinct axis indices of a field with ``n_axes`` axes."""
    try:
        dims = tuple(operator.index(d) for d in dims)
    except TypeError:
        raise InputTypeError(f"dims: expected one or two axis indices, got {dims!r}") from None
    if not 1 <= len(dims) <= 2 or len(set(dims)) != len(dims) or not all(0 <= d < n_axes for d in dims):
        raise InputError(f"dims: expected one or two distinct axis indices in 0..{n_axes - 1}, got {dims}")
    return dims


def save(fig, path, dpi=150):
    """Lay out a figure, save it atomically (never a half-written file) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        The format follows the extension (png when there is none).
    dpi : float
        Resolution.

    Raises
    ------
    InputError
        The extension is not a format matplotlib can write, or the file cannot be written.

    Examples
    --------
    >>> import os
    >>> import mimopi as mp
    >>> import matplotlib.pyplot as plt
    >>> fig, ax = plt.subplots()
    >>> _ = ax.plot([0, 1], [1, 0])
    >>> mp.plots.save(fig, "line.png")
    >>> os.path.getsize("line.png") > 0
    True
    """
    plt = pyplot()
    if fig.get_layout_engine() is None:  # the API's own figures are laid out by constrained layout
        fig.tight_layout()
    atomic_savefig(fig, path, dpi=dpi)
    plt.close(fig)


# ------------------------------------------------------------ simulation plots
_GREEK = {
    "alpha",
    "beta",
    "gamma",
    "delta",
    "epsilon",
    "zeta",
    "eta",
    "theta",
    "kappa",
    "lambda",
    "mu",
    "nu",
    "xi",
    "pi",
    "rho",
    "sigma",
    "tau",
    "phi",
    "chi",
    "psi",
    "omega",
    "Gamma",
    "Delta",
    "Theta",
    "Phi",
    "Psi",
    "Omega",
}


def _tex_part(word):
    if word in _GREEK:
        return "\\" + word
    if len(word) == 1 or word.isdigit():
        return word
    return rf"\mathrm{{{word}}}"


def _split_name(name):
    """``"e_chi"`` -> (``"e"``, ``"\\chi"``); ``"e1"`` -> (``"e"``, ``"1"``); ``"theta"`` -> (``"\\theta"``, "")."""
    if "_" in name:
        base, sub = name.split("_", 1)
        return _tex_part(base), _tex_part(sub.replace("_", ""))
    m = re.fullmatch(r"([A-Za-z]+?)(\d+)", name)
    if m:
        return _tex_part(m.group(1)), m.group(2)
    return _tex_part(name), ""


def rate_unit(unit):
    if not unit or unit == "-":
        return "1/s"
    if unit.endswith("/s"):
        return unit + "\u00b2"  # rad/s -> rad/s^2
    return f"{unit}/s"


def signal_label(name, unit, derivative=False, absolute=False):
    """Mathtext label of a signal, e.g. ``$\\dot{e}_{\\chi}$ [rad/s]``; no unit bracket when ``unit`` is None."""
    if not re.fullmatch(r"[A-Za-z0-9_]+", name):  # "h1 err": plain text (mathtext would drop the space)
        text = f"d({name})/dt" if derivative else name
        if derivative and unit is not None:
            unit = rate_unit(unit)
        text = f"|{text}|" if absolute else text
        return f"{text} [{unit}]" if unit and unit != "-" else text
    base, sub = _split_name(name)
    if derivative:
        base = rf"\dot{{{base}}}"
        if unit is not None:
            unit = rate_unit(unit)
    core = f"{base}_{{{sub}}}" if sub else base
    sym = rf"$|{core}|$" if absolute else rf"${core}$"
    return f"{sym} [{unit}]" if unit and unit != "-" else sym


def signal_names(tr):
    meta = tr.metadata
    n, m = tr.n, tr.m
    return (
        meta.get("state_names") or [f"e{i + 1}" for i in range(n)],
        meta.get("state_units") or [""] * n,
        meta.get("input_names") or [f"u{i + 1}" for i in range(m)],
        meta.get("input_units") or [""] * m,
    )


def shade(ax, t, mask, color, label=None):
    """Shade the time intervals where ``mask`` is True."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1
    for k, (a, b) in enumerate(zip(starts, stops)):
        ax.axvspan(
            t[a],
            t[b] if b > a else t[min(a + 1, t.size - 1)],
            color=color,
            alpha=0.18,
            lw=0,
            label=label if k == 0 else None,
        )
