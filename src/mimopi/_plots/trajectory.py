"""Time curves and phase portraits of runs, and the dissipation inequality along a run."""

from __future__ import annotations

import numpy as np

from .._indices import pointwise_index
from ..exceptions import InputError, InputTypeError
from ._base import field_slice, legend_with_zero_line, pyplot, rate_unit, shade, signal_label, signal_names
from .field import plot_field


def plot_trajectory(trajectory, axes=None, title=None):
    """Overview of one run: error, error rate, and each applied input and its rate with their limits.

    Rows: ``e(t)`` | ``de/dt(t)``, then one row per input: ``u_j(t)`` (with the
    command ``u_cmd`` dotted and the magnitude limits dashed; shaded where the
    magnitude limit is active) | ``du_j/dt`` (with the rate limits; shaded where the
    rate limiter slews).

    Parameters
    ----------
    trajectory : Trajectory
    axes : array of Axes (1 + m, 2), optional
        Default: a new figure.
    title : str, optional
        Default: the plant, preset, limits, anti-windup, integrator and final ``|e|``.

    Returns
    -------
    ndarray of Axes, shape (1 + m, 2)

    See Also
    --------
    Trajectory.plot, plot_time_response, plot_phase_portrait

    Examples
    --------
    >>> import mimopi as mp
    >>> tr = mp.simulate(mp.examples.uav_guidance(), t_end=2.0)
    >>> mp.plots.plot_trajectory(tr).shape
    (3, 2)
    """
    plt = pyplot()
    tr = trajectory
    sn, su, un, uu = signal_names(tr)
    m = tr.m
    if axes is None:
        fig, axes = plt.subplots(
            1 + m, 2, figsize=(11, 2.3 * (1 + m) + 0.6), sharex=True, squeeze=False, layout="constrained"
        )
    else:
        axes = np.asarray(axes).reshape(1 + m, 2)
        fig = axes[0, 0].figure
    lim = tr.metadata.get("limits") or {}
    t = tr.t
    for i in range(tr.n):
        axes[0, 0].plot(t, tr.e[:, i], label=signal_label(sn[i], su[i]))
        axes[0, 1].plot(t, tr.e_dot[:, i], label=signal_label(sn[i], su[i], derivative=True))
    axes[0, 0].set_ylabel("error")
    axes[0, 1].set_ylabel("error rate")
    for ax in axes[0]:
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.legend(fontsize=8, loc="upper right")
    for j in range(m):
        ax_u, ax_r = axes[1 + j]
        ax_u.plot(t, tr.u[:, j], color=f"C{j}", label=f"applied {signal_label(un[j], None)}")
        if not np.allclose(tr.u_cmd[:, j], tr.u[:, j]):
            ax_u.plot(t, tr.u_cmd[:, j], color=f"C{j}", ls=":", lw=1.0, label="command")
        ax_r.plot(t, tr.u_dot[:, j], color=f"C{j}", label=f"applied {signal_label(un[j], None, derivative=True)}")
        for key, ax in (("u", ax_u), ("du", ax_r)):
            lo = (lim.get(f"{key}_min") or [None] * m)[j]
            hi = (lim.get(f"{key}_max") or [None] * m)[j]
            for k, b in enumerate(v for v in (lo, hi) if v is not None):
                ax.axhline(
                    b,
                    color="k",
                    ls="--",
                    lw=0.9,
                    label=("magnitude limit" if key == "u" else "rate limit") if k == 0 else None,
                )
        shade(ax_u, t, tr.saturated[:, j], "C3", "saturated")
        shade(ax_r, t, tr.rate_limited[:, j], "C1", "rate-limited")
        if lim.get("u_min") is not None:
            lo, hi = lim["u_min"][j], lim["u_max"][j]
            if lo is not None and hi is not None:
                span = hi - lo
                data_lo = min(lo, float(np.min(tr.u[:, j])))
                data_hi = max(hi, float(np.max(tr.u[:, j])))
                ax_u.set_ylim(data_lo - 0.15 * span, data_hi + 0.15 * span)
        ax_u.set_ylabel(signal_label(un[j], uu[j]))
        ax_r.set_ylabel(signal_label(un[j], uu[j], derivative=True))
        ax_u.legend(fontsize=7, loc="upper right")
        ax_r.legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if title is None:
        meta = tr.metadata
        title = (
            f"{meta.get('plant')}: preset {meta.get('preset') or 'default'}, limits {meta.get('limits_setting')}, "
            f"anti-windup {meta.get('anti_windup') or 'none'}, {meta.get('method')}; final |e| = {tr.final_error:.3g}"
        )
    fig.suptitle(title, fontsize=10)
    return axes


def plot_time_response(trajectories, axes=None, components=None, log=False, title=None):
    """``|e_i(t)|`` and ``|de_i/dt(t)|`` of one or several runs (the paper's Fig. 4).

    Parameters
    ----------
    trajectories : Trajectory or sequence of Trajectory
        One colour per run (its ``label`` in the legend), one line style per component.
    axes : pair of Axes, optional
    components : sequence of int, optional
        Error components to show (default all).
    log : bool
        Logarithmic y axes.
    title : str, optional

    Returns
    -------
    ndarray of two Axes

    See Also
    --------
    Trajectory.plot, plot_trajectory

    Examples
    --------
    >>> import mimopi as mp
    >>> uav = mp.examples.uav_guidance()
    >>> runs = [mp.simulate(uav, t_end=2.0, label="limits"), mp.simulate(uav, t_end=2.0, limits=None, label="none")]
    >>> axes = mp.plots.plot_time_response(runs, log=True)
    >>> len(axes), axes[0].get_yscale()
    (2, 'log')
    """
    plt = pyplot()
    trs = _as_list(trajectories)
    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(8, 6.2), sharex=True, layout="constrained")
    axes = np.asarray(axes).reshape(-1)
    styles = ["-", "--", ":", "-."]
    sn, su, _, _ = signal_names(trs[0])
    comps = list(range(trs[0].n)) if components is None else list(components)
    shared = len({su[i] for i in comps}) == 1  # one unit on the axis, else units in the legend
    for k, tr in enumerate(trs):
        lab = tr.label or f"run {k + 1}"
        for c_i, i in enumerate(comps):
            # several runs: a colour per run, a line style per component; one run: a colour per component
            color, ls = (f"C{k}", styles[c_i % len(styles)]) if len(trs) > 1 else (f"C{c_i}", "-")
            prefix = f"{lab}: " if len(trs) > 1 or tr.label else ""
            unit = None if shared else su[i]
            axes[0].plot(
                tr.t,
                np.abs(tr.e[:, i]),
                color=color,
                ls=ls,
                lw=1.2,
                label=f"{prefix}{signal_label(sn[i], unit, absolute=True)}",
            )
            axes[1].plot(
                tr.t,
                np.abs(tr.e_dot[:, i]),
                color=color,
                ls=ls,
                lw=1.2,
                label=f"{prefix}{signal_label(sn[i], unit, derivative=True, absolute=True)}",
            )
    unit = su[comps[0]] if comps and shared else ""
    axes[0].set_ylabel(f"$|e_i(t)|$ [{unit}]" if unit and unit != "-" else "$|e_i(t)|$")
    axes[1].set_ylabel(f"$|\\dot e_i(t)|$ [{rate_unit(unit)}]" if unit or shared else "$|\\dot e_i(t)|$")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        if log:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2 if len(trs) * len(comps) > 4 else 1, loc="upper right")
    if title is None:
        title = "Absolute error and error rate"
    axes[0].set_title(title, fontsize=10)
    return axes


def plot_phase_portrait(
    trajectories,
    ax=None,
    field=None,
    dims=(0, 1),
    convention="theorem",
    grid=None,
    regions=(),
    vmin=None,
    vmax=None,
    colorbar=True,
    title=None,
):
    """Error trajectories over the heatmap of ``L_K(e)`` with its zero line (the paper's Fig. 2).

    Parameters
    ----------
    trajectories : Trajectory or sequence of Trajectory
        Runs of one plant under one gain (the heatmap is that gain's).
    ax : matplotlib Axes, optional
        Draw here; default a new figure.
    field : Field, optional
        The L_K(e) field to draw; default computed from the first run's plant and
        gains on the plant's ``heatmap_axes`` (the paper's grid for the UAV),
        extended with the same spacing to cover the trajectories, or on a
        121 x 121 grid around them.
    dims : (int, int)
        The two error components on the x and y axes (others are fixed at 0 in
        the heatmap).
    convention : {"theorem", "paper-code"}
        How M_K is computed for the default field.
    grid : sequence of 1-d arrays, optional
        Explicit heatmap axes (one per error component).
    regions : sequence of Box
        Boxes to outline (e.g. the certificate's region).
    vmin, vmax : float, optional
        Colour range of the heatmap.
    colorbar : bool
    title : str, optional

    Returns
    -------
    matplotlib Axes

    See Also
    --------
    Trajectory.plot, plot_field, pointwise_index

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> uav = mp.examples.uav_guidance()
    >>> tr = mp.simulate(uav, t_end=2.0)
    >>> grid = [np.linspace(-1.2, 0.2, 15), np.linspace(-0.6, 0.2, 9)]
    >>> ax = mp.plots.plot_phase_portrait(tr, grid=grid)
    >>> print(ax.get_title())
    Phase portrait over ... (uav, theorem)
    """
    plt = pyplot()
    trs = _as_list(trajectories)
    tr0 = trs[0]
    dx, dy = dims
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 5.6), layout="constrained")
    if field is None:
        if tr0.plant is None or tr0.gains is None:
            raise InputError("field: the trajectory carries no plant; pass field=pointwise_index(...)")
        axes = grid if grid is not None else _portrait_grid(tr0.plant, trs, dims, regions)
        field = pointwise_index(tr0.plant, tr0.gains, axes, convention=convention)
    plot_field(field, ax=ax, dims=dims, vmin=vmin, vmax=vmax, colorbar=colorbar, title="")
    for k, tr in enumerate(trs):
        lab = tr.label or f"run {k + 1}: e(0) = ({tr.e[0, dx]:.3g}, {tr.e[0, dy]:.3g})"
        color = ["k", "C2", "m", "C1", "C4", "C5"][k % 6]
        ax.plot(tr.e[:, dx], tr.e[:, dy], color=color, lw=1.3, label=lab)
        ax.plot(tr.e[0, dx], tr.e[0, dy], marker="o", color=color, ms=6, ls="none")
        ax.plot(tr.e[-1, dx], tr.e[-1, dy], marker="x", color=color, ms=7, ls="none")
    for box in regions:
        lo, hi = box.lo, box.hi
        xs = [lo[dx], hi[dx], hi[dx], lo[dx], lo[dx]]
        ys = [lo[dy], lo[dy], hi[dy], hi[dy], lo[dy]]
        ax.plot(xs, ys, color="0.15", lw=1.0, ls="-.", label=f"region {box.name or ''}".strip())
    from matplotlib.lines import Line2D

    ends = [
        (Line2D([], [], marker="o", color="0.3", ls="none"), "start"),
        (Line2D([], [], marker="x", color="0.3", ls="none"), "end (t_end)"),
    ]
    legend_with_zero_line(ax, field_slice(field, dims)[2], ends, fontsize=7, loc="best", framealpha=0.85)
    if title is None:
        title = rf"Phase portrait over $\mathcal{{L}}_K(e)$ ({tr0.metadata.get('plant')}, {convention})"
    ax.set_title(title, fontsize=10)
    return ax


def _portrait_grid(plant, trs, dims, regions=()):
    n = plant.n
    lo = np.min([tr.e.min(axis=0) for tr in trs] + [b.lo for b in regions], axis=0)
    hi = np.max([tr.e.max(axis=0) for tr in trs] + [b.hi for b in regions], axis=0)
    base = getattr(plant, "heatmap_axes", None)
    if base is not None and len(base) == n:
        spans = [np.ptp(np.asarray(base[i], dtype=float)) for i in dims]
        if all(hi[i] - lo[i] < 0.2 * sp for i, sp in zip(dims, spans)):
            base = None  # the runs are small against the plant's grid: zoom in on them
    axes = []
    for i in range(n):
        if i not in dims:
            axes.append(np.array([0.0]))
            continue
        pad = 0.05 * max(hi[i] - lo[i], 1e-3)
        a, b = lo[i] - pad, hi[i] + pad
        if base is not None and len(base) == n and np.asarray(base[i]).size > 1:
            g = np.asarray(base[i], dtype=float)
            h = float(g[1] - g[0])
            below = np.arange(g[0] - h, a - h, -h)[::-1] if a < g[0] else np.array([])
            above = np.arange(g[-1] + h, b + h, h) if b > g[-1] else np.array([])
            axes.append(np.concatenate([below, g, above]))
        else:
            pad = 0.2 * max(hi[i] - lo[i], 1e-3)
            a, b = min(lo[i] - pad, -pad), max(hi[i] + pad, pad)
            axes.append(np.linspace(a, b, 121))
    return axes


def plot_dissipation(check, ax=None, title=None):
    """Running sides of the dissipation inequality of a :class:`~mimopi.DissipationCheck`.

    ``int_0^t ||s||^2`` against ``gamma^2 int_0^t ||dw/dt||^2 + s(0)^T P s(0)``; a check that does not
    apply is drawn as its reason.

    Parameters
    ----------
    check : DissipationCheck
    ax : Axes, optional
    title : str, optional
        Default: whether the inequality holds, and its worst margin.

    Returns
    -------
    matplotlib Axes

    See Also
    --------
    check_dissipation, DissipationCheck.plot

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import linear_plant
    >>> plant, K = linear_plant([[-1.0]], [[1.0]]), mp.PIGains([[-2.0]], [[-3.0]])
    >>> cert = mp.certify(plant, K, mp.Box([-1.0], [1.0]), level="lyapunov")
    >>> tr = mp.simulate(plant, K, [0.5], 3.0, limits=None, dt=0.05, rtol=1e-10, atol=1e-12)
    >>> ax = mp.plots.plot_dissipation(mp.check_dissipation(tr, cert))
    >>> ax.get_title()  # doctest: +ELLIPSIS
    'Dissipation inequality holds: worst margin ...'
    """
    plt = pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
    if not check.applies:
        ax.text(
            0.5,
            0.5,
            f"check does not apply:\n{check.reason}",
            ha="center",
            va="center",
            wrap=True,
            transform=ax.transAxes,
            fontsize=9,
        )
        ax.set_axis_off()
        return ax
    d = check.details
    t = d["t"]
    ax.plot(t, d["lhs_t"], color="C0", label=r"$\int_0^t \|s\|^2\,d\tau$")
    ax.plot(
        t,
        d["rhs_t"],
        color="C3",
        ls="--",
        label=rf"$\gamma^2\int_0^t \|\dot\omega\|^2\,d\tau + s(0)^TPs(0)$, $\gamma$={check.gamma:.4g}",
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"integrated energy, $s = [\dot e;\, Ce]$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if title is None:
        title = (
            f"Dissipation inequality {'holds' if check.holds else 'FAILS'}: worst margin {check.margin:.3g} "
            f"at t = {check.margin_time:.3g} s"
        )
    ax.set_title(title, fontsize=10)
    return ax


def _is_trajectory(obj):
    # By its fields, not its class: the simulation layer imports this module, not the other way round.
    return all(hasattr(obj, a) for a in ("t", "e", "e_dot", "u", "metadata"))


def _as_list(trajectories):
    if _is_trajectory(trajectories):
        return [trajectories]
    trs = list(trajectories) if hasattr(trajectories, "__iter__") and not isinstance(trajectories, (str, bytes)) else []
    if not trs or not all(_is_trajectory(tr) for tr in trs):
        raise InputTypeError("trajectories: expected a Trajectory or a non-empty sequence of them")
    return trs
