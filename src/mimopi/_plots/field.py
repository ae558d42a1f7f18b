"""Heatmaps of L_K(e) with the zero line (the paper's Figs. 1-2 backgrounds)."""

from __future__ import annotations

from ..exceptions import InputError
from ._base import (
    axis_label,
    check_dims,
    color_range,
    crosses_zero,
    field_norm,
    field_slice,
    legend_with_zero_line,
    pyplot,
)


def plot_field(
    field,
    ax=None,
    dims=None,
    zero_line=True,
    origin=True,
    cmap="RdBu_r",
    vmin=None,
    vmax=None,
    colorbar=True,
    title=None,
):
    r"""Heatmap of ``L_K(e)`` over two error axes, with the zero line ``L_K(e) = 0``.

    Parameters
    ----------
    field : Field
        The pointwise index on a grid (:func:`mimopi.pointwise_index`).
    ax : matplotlib Axes, optional
        Draw here; default a new figure.
    dims : (int, int) or (int,), optional
        The two axes to show (x, y); default the two longest non-singleton axes.
        A one-dimensional field (or one axis) is drawn as a curve.
    zero_line : bool
        Draw the contour ``L_K(e) = 0`` (the boundary of the dissipativity domain).
    origin : bool
        Mark the origin.
    cmap : str or matplotlib Colormap
        Diverging colour map, centred on 0 by :func:`field_norm`.
    vmin, vmax : float, optional
        Shared colour limits (to compare several fields on one scale).
    colorbar : bool
        Add a colour bar.
    title : str, optional
        Default: the plant, ``M_K`` and the convention.

    Returns
    -------
    matplotlib Axes

    Raises
    ------
    InputError
        ``dims`` is not one or two distinct axis indices of the field, or the field is a single point.

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> plant = mp.examples.uav_guidance()
    >>> axes = (np.linspace(-1.0, 1.0, 21), np.linspace(-0.5, 0.5, 11))
    >>> ax = mp.plots.plot_field(mp.pointwise_index(plant, mp.examples.K_STAR, axes))
    >>> print(ax.get_xlabel(), "|", ax.get_ylabel())
    $e_\chi$ [rad] | $e_\gamma$ [rad]
    """
    names = field.state_names or tuple(f"e{i + 1}" for i in range(len(field.axes)))
    units = field.state_units or ("",) * len(field.axes)
    free = [i for i, a in enumerate(field.axes) if a.size > 1]
    if dims is None:
        if not free:
            raise InputError("field: every axis of the grid is a single point; there is nothing to draw")
        dims = tuple(sorted(sorted(free, key=lambda i: -field.axes[i].size)[:2]))
    else:
        dims = check_dims(dims, len(field.axes))
    plt = pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    if len(dims) == 1 or len(free) == 1:
        d = dims[0]
        idx = tuple(slice(None) if i == d else 0 for i in range(len(field.axes)))
        ax.plot(field.axes[d], field.values[idx], color="C0", label=r"$\mathcal{L}_K(e)$")
        ax.axhline(0.0, color="k", lw=0.8, ls="--", label="zero line")
        ax.set_xlabel(axis_label(names[d], units[d]))
        ax.set_ylabel(r"$\mathcal{L}_K(e)$ [1/s]")
        ax.legend()
    else:
        dx, dy, Z = field_slice(field, dims)
        X, Y = field.axes[dx], field.axes[dy]
        mesh = ax.pcolormesh(X, Y, Z, shading="nearest", cmap=cmap, norm=field_norm(Z, vmin, vmax))
        if colorbar:
            cb = ax.figure.colorbar(mesh, ax=ax)
            cb.set_label(r"$\mathcal{L}_K(e)$ [1/s]")
            cb.ax.set_ylim(*color_range(Z, vmin, vmax))  # a one-signed range: not the unused half of the norm
        if zero_line and crosses_zero(Z):
            ax.contour(X, Y, Z, levels=[0.0], colors="k", linewidths=1.4, linestyles="--")
        if origin:
            ax.plot(
                [0],
                [0],
                marker="*",
                color="gold",
                markeredgecolor="k",
                markersize=12,
                ls="none",
                label="origin",
                zorder=5,
            )
        ax.set_xlabel(axis_label(names[dx], units[dx]))
        ax.set_ylabel(axis_label(names[dy], units[dy]))
        legend_with_zero_line(ax, Z, show=zero_line, loc="best", fontsize=8, framealpha=0.85)
    if title is None:
        title = rf"Pointwise index $\mathcal{{L}}_K(e)$ ({field.plant_name}, $M_K$={field.M:.3g}, {field.convention})"
    ax.set_title(title, fontsize=10)
    return ax
