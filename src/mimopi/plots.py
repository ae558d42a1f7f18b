"""Figures: L_K(e) heatmaps with the zero line (and, in other modules, portraits and time curves).

matplotlib is imported lazily with the Agg backend when no display is set, so
the library works on headless machines.
"""

from __future__ import annotations

import numpy as np


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg",) and not _has_display():
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _has_display():
    import os

    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.environ.get("MPLBACKEND"))


def axis_label(name, unit):
    pretty = {"e_chi": r"$e_\chi$", "e_gamma": r"$e_\gamma$", "phi": r"$\phi$", "n_z": r"$n_z$"}.get(name, name)
    return f"{pretty} [{unit}]" if unit and unit != "-" else pretty


def field_norm(values, vmin=None, vmax=None):
    """A diverging norm centred on 0 (negative = dissipative = blue)."""
    from matplotlib.colors import Normalize, TwoSlopeNorm

    finite = np.asarray(values)[np.isfinite(values)]
    lo = float(finite.min()) if vmin is None else float(vmin)
    hi = float(finite.max()) if vmax is None else float(vmax)
    if lo < 0 < hi:
        return TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)
    return Normalize(vmin=lo, vmax=hi)


def plot_field(field, ax=None, dims=None, zero_line=True, origin=True, cmap="RdBu_r", vmin=None, vmax=None,
               colorbar=True, title=None):
    """Heatmap of ``L_K(e)`` over two error axes, with the zero line ``L_K(e) = 0``.

    Parameters
    ----------
    field : Field
    ax : matplotlib Axes, optional
    dims : (int, int), optional
        The two axes to show (x, y); default the two longest non-singleton axes.
        A one-dimensional field is drawn as a curve.
    zero_line : bool
        Draw the contour ``L_K(e) = 0`` (the boundary of the dissipativity domain).
    vmin, vmax : float, optional
        Shared colour limits (to compare several fields on one scale).

    Returns
    -------
    matplotlib Axes
    """
    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4.5))
    names = field.state_names or tuple(f"e{i + 1}" for i in range(len(field.axes)))
    units = field.state_units or ("",) * len(field.axes)
    free = [i for i, a in enumerate(field.axes) if a.size > 1]
    if dims is None:
        dims = tuple(sorted(sorted(free, key=lambda i: -field.axes[i].size)[:2]))
    if len(dims) == 1 or len(free) == 1:
        d = dims[0]
        idx = tuple(slice(None) if i == d else 0 for i in range(len(field.axes)))
        ax.plot(field.axes[d], field.values[idx], color="C0", label=r"$\mathcal{L}_K(e)$")
        ax.axhline(0.0, color="k", lw=0.8, ls="--", label="zero line")
        ax.set_xlabel(axis_label(names[d], units[d]))
        ax.set_ylabel(r"$\mathcal{L}_K(e)$ [1/s]")
        ax.legend()
    else:
        dx, dy = dims
        idx = tuple(slice(None) if i in (dx, dy) else 0 for i in range(len(field.axes)))
        Z = field.values[idx]
        if dx > dy:
            Z = Z.T
        Z = Z.T  # rows = y
        X, Y = field.axes[dx], field.axes[dy]
        norm = field_norm(Z, vmin, vmax)
        mesh = ax.pcolormesh(X, Y, Z, shading="nearest", cmap=cmap, norm=norm)
        if colorbar:
            cb = ax.figure.colorbar(mesh, ax=ax)
            cb.set_label(r"$\mathcal{L}_K(e)$ [1/s]")
        if zero_line and np.nanmin(Z) < 0 < np.nanmax(Z):
            ax.contour(X, Y, Z, levels=[0.0], colors="k", linewidths=1.4, linestyles="--")
        if origin:
            ax.plot([0], [0], marker="*", color="gold", markeredgecolor="k", markersize=12, ls="none", label="origin")
        ax.set_xlabel(axis_label(names[dx], units[dx]))
        ax.set_ylabel(axis_label(names[dy], units[dy]))
        from matplotlib.lines import Line2D

        handles, labels = ax.get_legend_handles_labels()
        if zero_line and np.nanmin(Z) < 0 < np.nanmax(Z):
            handles = [Line2D([], [], color="k", ls="--", lw=1.4)] + handles
            labels = [r"zero line $\mathcal{L}_K(e)=0$"] + labels
        if handles:
            ax.legend(handles, labels, loc="best", fontsize=8, framealpha=0.85)
    if title is None:
        title = rf"Pointwise index $\mathcal{{L}}_K(e)$ ({field.plant_name}, $M_K$={field.M:.3g}, {field.convention})"
    ax.set_title(title, fontsize=10)
    return ax


def save(fig, path, dpi=150):
    """Save a figure atomically and close it."""
    from ._io import atomic_savefig

    plt = _pyplot()
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=dpi)
    plt.close(fig)
