"""Figures: L_K(e) heatmaps with the zero line, phase portraits over them, time curves of runs.

matplotlib is imported lazily with the Agg backend when no display is set, so
the library works on headless machines.
"""

from __future__ import annotations

import operator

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
    """A diverging norm centred on 0 (negative = dissipative = blue, 0 = white).

    The colour range is ``[vmin, vmax]`` (default: the finite values' range). When
    that range has one sign the norm is symmetric about 0, so the colours still
    say which side of 0 a value is on (a one-sided ``Normalize`` would paint the
    least dissipative value of an all-negative field red); :func:`plot_field`
    then shows only ``[vmin, vmax]`` on the colour bar.
    """
    from matplotlib.colors import Normalize, TwoSlopeNorm

    lo, hi = _color_range(values, vmin, vmax)
    if lo < 0 < hi:
        return TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)
    half = max(abs(lo), abs(hi)) or 1.0
    return Normalize(vmin=-half, vmax=half)


def _color_range(values, vmin, vmax):
    finite = np.asarray(values)[np.isfinite(values)]
    lo = float(finite.min()) if vmin is None else float(vmin)
    hi = float(finite.max()) if vmax is None else float(vmax)
    return lo, hi


def _field_slice(field, dims):
    """``(dx, dy, Z)``: the 2-d slice of the field shown on axes (x, y), rows = y (other axes at index 0)."""
    dx, dy = dims
    idx = tuple(slice(None) if i in (dx, dy) else 0 for i in range(len(field.axes)))
    Z = field.values[idx]
    return dx, dy, (Z if dx > dy else Z.T)


def _crosses_zero(Z):
    return bool(np.nanmin(Z) < 0 < np.nanmax(Z))


def _legend_with_zero_line(ax, Z, extra=(), show=True, **kwargs):
    """The axes' legend, led by a proxy for the contour ``L_K(e) = 0`` when the slice ``Z`` crosses zero,
    or by a note that it does not (a reader looking for the zero line should not have to guess)."""
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    if show and _crosses_zero(Z):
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


def _check_dims(dims, n_axes):
    """``dims`` as a tuple of one or two distinct axis indices of a field with ``n_axes`` axes."""
    try:
        dims = tuple(operator.index(d) for d in dims)
    except TypeError:
        raise TypeError(f"dims: expected one or two axis indices, got {dims!r}") from None
    if not 1 <= len(dims) <= 2 or len(set(dims)) != len(dims) or not all(0 <= d < n_axes for d in dims):
        raise ValueError(f"dims: expected one or two distinct axis indices in 0..{n_axes - 1}, got {dims}")
    return dims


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
    names = field.state_names or tuple(f"e{i + 1}" for i in range(len(field.axes)))
    units = field.state_units or ("",) * len(field.axes)
    free = [i for i, a in enumerate(field.axes) if a.size > 1]
    if dims is None:
        dims = tuple(sorted(sorted(free, key=lambda i: -field.axes[i].size)[:2]))
    else:
        dims = _check_dims(dims, len(field.axes))
    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4.5))
    if len(dims) == 1 or len(free) == 1:
        d = dims[0]
        idx = tuple(slice(None) if i == d else 0 for i in range(len(field.axes)))
        ax.plot(field.axes[d], field.values[idx], color="C0", label=r"$\mathcal{L}_K(e)$")
        ax.axhline(0.0, color="k", lw=0.8, ls="--", label="zero line")
        ax.set_xlabel(axis_label(names[d], units[d]))
        ax.set_ylabel(r"$\mathcal{L}_K(e)$ [1/s]")
        ax.legend()
    else:
        dx, dy, Z = _field_slice(field, dims)
        X, Y = field.axes[dx], field.axes[dy]
        mesh = ax.pcolormesh(X, Y, Z, shading="nearest", cmap=cmap, norm=field_norm(Z, vmin, vmax))
        if colorbar:
            cb = ax.figure.colorbar(mesh, ax=ax)
            cb.set_label(r"$\mathcal{L}_K(e)$ [1/s]")
            cb.ax.set_ylim(*_color_range(Z, vmin, vmax))  # a one-signed range: not the unused half of the norm
        if zero_line and _crosses_zero(Z):
            ax.contour(X, Y, Z, levels=[0.0], colors="k", linewidths=1.4, linestyles="--")
        if origin:
            ax.plot([0], [0], marker="*", color="gold", markeredgecolor="k", markersize=12, ls="none", label="origin")
        ax.set_xlabel(axis_label(names[dx], units[dx]))
        ax.set_ylabel(axis_label(names[dy], units[dy]))
        _legend_with_zero_line(ax, Z, show=zero_line, loc="best", fontsize=8, framealpha=0.85)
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


# ------------------------------------------------------------ simulation plots
_GREEK = {"alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "kappa", "lambda", "mu", "nu", "xi",
          "pi", "rho", "sigma", "tau", "phi", "chi", "psi", "omega", "Gamma", "Delta", "Theta", "Phi", "Psi", "Omega"}


def _tex_part(word):
    if word in _GREEK:
        return "\\" + word
    if len(word) == 1 or word.isdigit():
        return word
    return rf"\mathrm{{{word}}}"


def _split_name(name):
    """``"e_chi"`` -> (``"e"``, ``"\\chi"``); ``"e1"`` -> (``"e"``, ``"1"``); ``"theta"`` -> (``"\\theta"``, "")."""
    import re

    if "_" in name:
        base, sub = name.split("_", 1)
        return _tex_part(base), _tex_part(sub.replace("_", ""))
    m = re.fullmatch(r"([A-Za-z]+?)(\d+)", name)
    if m:
        return _tex_part(m.group(1)), m.group(2)
    return _tex_part(name), ""


def _rate_unit(unit):
    if not unit or unit == "-":
        return "1/s"
    if unit.endswith("/s"):
        return unit + "\u00b2"  # rad/s -> rad/s^2
    return f"{unit}/s"


def _signal_label(name, unit, derivative=False, absolute=False):
    """Mathtext label of a signal, e.g. ``$\\dot{e}_{\\chi}$ [rad/s]``; no unit bracket when ``unit`` is None."""
    base, sub = _split_name(name)
    if derivative:
        base = rf"\dot{{{base}}}"
        if unit is not None:
            unit = _rate_unit(unit)
    core = f"{base}_{{{sub}}}" if sub else base
    sym = rf"$|{core}|$" if absolute else rf"${core}$"
    return f"{sym} [{unit}]" if unit and unit != "-" else sym


def _names(tr):
    meta = tr.metadata
    n, m = tr.n, tr.m
    return (
        meta.get("state_names") or [f"e{i + 1}" for i in range(n)],
        meta.get("state_units") or [""] * n,
        meta.get("input_names") or [f"u{i + 1}" for i in range(m)],
        meta.get("input_units") or [""] * m,
    )


def _shade(ax, t, mask, color, label=None):
    """Shade the time intervals where ``mask`` is True."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1
    for k, (a, b) in enumerate(zip(starts, stops)):
        ax.axvspan(t[a], t[b] if b > a else t[min(a + 1, t.size - 1)], color=color, alpha=0.18, lw=0,
                   label=label if k == 0 else None)


def plot_trajectory(trajectory, axes=None, title=None):
    """Overview of one run: error, error rate, and each applied input and its rate with their limits.

    Rows: ``e(t)`` | ``de/dt(t)``, then one row per input: ``u_j(t)`` (with the
    command ``u_cmd`` dotted and the magnitude limits dashed; shaded where the
    magnitude limit is active) | ``du_j/dt`` (with the rate limits; shaded where the
    rate limiter slews).

    Returns
    -------
    ndarray of Axes, shape (1 + m, 2)
    """
    plt = _pyplot()
    tr = trajectory
    sn, su, un, uu = _names(tr)
    m = tr.m
    if axes is None:
        fig, axes = plt.subplots(1 + m, 2, figsize=(11, 2.3 * (1 + m) + 0.6), sharex=True, squeeze=False)
    else:
        axes = np.asarray(axes).reshape(1 + m, 2)
        fig = axes[0, 0].figure
    lim = tr.metadata.get("limits") or {}
    t = tr.t
    for i in range(tr.n):
        axes[0, 0].plot(t, tr.e[:, i], label=_signal_label(sn[i], su[i]))
        axes[0, 1].plot(t, tr.e_dot[:, i], label=_signal_label(sn[i], su[i], derivative=True))
    axes[0, 0].set_ylabel("error")
    axes[0, 1].set_ylabel("error rate")
    for ax in axes[0]:
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.legend(fontsize=8, loc="upper right")
    for j in range(m):
        ax_u, ax_r = axes[1 + j]
        ax_u.plot(t, tr.u[:, j], color=f"C{j}", label=f"applied {_signal_label(un[j], None)}")
        if not np.allclose(tr.u_cmd[:, j], tr.u[:, j]):
            ax_u.plot(t, tr.u_cmd[:, j], color=f"C{j}", ls=":", lw=1.0, label="command")
        ax_r.plot(t, tr.u_dot[:, j], color=f"C{j}", label=f"applied {_signal_label(un[j], None, derivative=True)}")
        for key, ax in (("u", ax_u), ("du", ax_r)):
            lo = (lim.get(f"{key}_min") or [None] * m)[j]
            hi = (lim.get(f"{key}_max") or [None] * m)[j]
            for k, b in enumerate(v for v in (lo, hi) if v is not None):
                ax.axhline(b, color="k", ls="--", lw=0.9, label=("magnitude limit" if key == "u" else "rate limit") if k == 0 else None)
        _shade(ax_u, t, tr.saturated[:, j], "C3", "saturated")
        _shade(ax_r, t, tr.rate_limited[:, j], "C1", "rate-limited")
        if lim.get("u_min") is not None:
            lo, hi = lim["u_min"][j], lim["u_max"][j]
            if lo is not None and hi is not None:
                span = hi - lo
                data_lo = min(lo, float(np.min(tr.u[:, j])))
                data_hi = max(hi, float(np.max(tr.u[:, j])))
                ax_u.set_ylim(data_lo - 0.15 * span, data_hi + 0.15 * span)
        ax_u.set_ylabel(_signal_label(un[j], uu[j]))
        ax_r.set_ylabel(_signal_label(un[j], uu[j], derivative=True))
        ax_u.legend(fontsize=7, loc="upper right")
        ax_r.legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if title is None:
        meta = tr.metadata
        title = (f"{meta.get('plant')}: preset {meta.get('preset') or 'default'}, limits {meta.get('limits_setting')}, "
                 f"anti-windup {meta.get('anti_windup') or 'none'}, {meta.get('method')}; final |e| = {tr.final_error:.3g}")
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

    Returns
    -------
    ndarray of two Axes
    """
    plt = _pyplot()
    trs = _as_list(trajectories)
    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(8, 6.2), sharex=True)
    axes = np.asarray(axes).reshape(-1)
    styles = ["-", "--", ":", "-."]
    sn, su, _, _ = _names(trs[0])
    comps = list(range(trs[0].n)) if components is None else list(components)
    shared = len({su[i] for i in comps}) == 1  # one unit on the axis, else units in the legend
    for k, tr in enumerate(trs):
        lab = tr.label or f"run {k + 1}"
        for c_i, i in enumerate(comps):
            # several runs: a colour per run, a line style per component; one run: a colour per component
            color, ls = (f"C{k}", styles[c_i % len(styles)]) if len(trs) > 1 else (f"C{c_i}", "-")
            prefix = f"{lab}: " if len(trs) > 1 or tr.label else ""
            unit = None if shared else su[i]
            axes[0].plot(tr.t, np.abs(tr.e[:, i]), color=color, ls=ls, lw=1.2,
                         label=f"{prefix}{_signal_label(sn[i], unit, absolute=True)}")
            axes[1].plot(tr.t, np.abs(tr.e_dot[:, i]), color=color, ls=ls, lw=1.2,
                         label=f"{prefix}{_signal_label(sn[i], unit, derivative=True, absolute=True)}")
    unit = su[comps[0]] if comps and shared else ""
    axes[0].set_ylabel(f"$|e_i(t)|$ [{unit}]" if unit and unit != "-" else "$|e_i(t)|$")
    axes[1].set_ylabel(f"$|\\dot e_i(t)|$ [{_rate_unit(unit)}]" if unit or shared else "$|\\dot e_i(t)|$")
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


def plot_phase_portrait(trajectories, ax=None, field=None, dims=(0, 1), convention="theorem", grid=None,
                        regions=(), vmin=None, vmax=None, colorbar=True, title=None):
    """Error trajectories over the heatmap of ``L_K(e)`` with its zero line (the paper's Fig. 2).

    Parameters
    ----------
    trajectories : Trajectory or sequence of Trajectory
        Runs of one plant under one gain (the heatmap is that gain's).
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

    Returns
    -------
    matplotlib Axes
    """
    plt = _pyplot()
    trs = _as_list(trajectories)
    tr0 = trs[0]
    dx, dy = dims
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 5.6))
    if field is None:
        from .indices import pointwise_index

        if tr0.plant is None or tr0.gains is None:
            raise ValueError("field: the trajectory carries no plant; pass field=pointwise_index(...)")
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

    ends = [(Line2D([], [], marker="o", color="0.3", ls="none"), "start"),
            (Line2D([], [], marker="x", color="0.3", ls="none"), "end (t_end)")]
    _legend_with_zero_line(ax, _field_slice(field, dims)[2], ends, fontsize=7, loc="best",
                           framealpha=0.85)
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
    """Running sides of the dissipation inequality of a :class:`~mimopi.simulate.DissipationCheck`."""
    plt = _pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(7.5, 4.2))
    if not check.applies:
        ax.text(0.5, 0.5, f"check does not apply:\n{check.reason}", ha="center", va="center", wrap=True,
                transform=ax.transAxes, fontsize=9)
        ax.set_axis_off()
        return ax
    d = check.details
    t = d["t"]
    ax.plot(t, d["lhs_t"], color="C0", label=r"$\int_0^t \|s\|^2\,d\tau$")
    ax.plot(t, d["rhs_t"], color="C3", ls="--",
            label=rf"$\gamma^2\int_0^t \|\dot\omega\|^2\,d\tau + s(0)^TPs(0)$, $\gamma$={check.gamma:.4g}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"integrated energy, $s = [\dot e;\, Ce]$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if title is None:
        title = (f"Dissipation inequality {'holds' if check.holds else 'FAILS'}: worst margin {check.margin:.3g} "
                 f"at t = {check.margin_time:.3g} s")
    ax.set_title(title, fontsize=10)
    return ax


def _as_list(trajectories):
    from .simulate import Trajectory

    if isinstance(trajectories, Trajectory):
        return [trajectories]
    trs = list(trajectories)
    if not trs or not all(isinstance(tr, Trajectory) for tr in trs):
        raise TypeError("trajectories: expected a Trajectory or a non-empty sequence of them")
    return trs


_FAMILY_COLORS = {"linear-worst-case": "C0", "hinf-sinusoid": "C1", "multisine": "C2", "pulses": "C4",
                  "chirp": "C5", "initial-state": "C8"}


def plot_falsification(result, axes=None):
    """A :class:`~mimopi.falsify.FalsificationResult` on 2 x 2 axes.

    Top left: the ratio of every run (one colour per family; excluded runs as grey
    crosses on the bottom edge; verified runs circled) with the running worst and
    the violation line ratio = 1. Top right: the worst run's running sides of the
    inequality. Bottom: the worst run's error inside the region's bounds, and its
    disturbance rate ``dw/dt``.
    """
    plt = _pyplot()
    if axes is None:
        fig, axes = plt.subplots(2, 2, figsize=(12, 7.5))
    axes = np.asarray(axes).reshape(-1)
    ax = axes[0]
    runs = result.history
    ratios = result.ratios
    idx = np.arange(len(runs))
    finite = np.isfinite(ratios) & (ratios > 0)
    floor = float(np.nanmin(ratios[finite])) / 2 if finite.any() else 0.1
    for fam, color in _FAMILY_COLORS.items():
        sel = np.array([r.family == fam and r.valid and r.phase != "verify" for r in runs], dtype=bool) & finite
        if sel.any():
            ax.plot(idx[sel], ratios[sel], "o", ms=3.5, color=color, alpha=0.75, ls="none", label=fam)
    ver = np.array([r.phase == "verify" and r.valid for r in runs], dtype=bool) & finite
    if ver.any():
        ax.plot(idx[ver], ratios[ver], "o", ms=9, mfc="none", mec="k", mew=1.2, ls="none",
                label="verified (tight simulate)")
    exc = np.array([not r.valid for r in runs], dtype=bool)
    if exc.any():
        ax.plot(idx[exc], np.full(int(exc.sum()), floor), "x", color="0.55", ms=5, ls="none",
                label=f"excluded ({int(exc.sum())})")
    if finite.any():
        best = np.fmax.accumulate(np.where(finite, ratios, -np.inf))
        ax.step(idx[best > -np.inf], best[best > -np.inf], where="post", color="k", lw=1.0, label="worst so far")
    ax.axhline(1.0, color="C3", ls="--", lw=1.2, label="ratio = 1 (violation above)")
    ax.set_yscale("log")
    ax.set_xlabel("simulation")
    ax.set_ylabel(r"ratio $\max_t \int\|s\|^2 / (\gamma^2\int\|\dot\omega\|^2 + s_0^TPs_0)$")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="best", ncol=2, framealpha=0.85)
    worst = "-" if result.worst_ratio is None else f"{result.worst_ratio:.4g}"
    ax.set_title(f"Search: {result.n_evaluated} runs, {result.n_valid} valid, {result.n_excluded} excluded; "
                 f"worst ratio {worst}", fontsize=10)
    w = result.worst
    if w is None or w.trajectory is None:
        for a in axes[1:]:
            a.text(0.5, 0.5, "no valid verified run", ha="center", va="center", transform=a.transAxes)
            a.set_axis_off()
        return axes
    at = "" if w.ratio_time is None else f" at t = {w.ratio_time:.3g} s"
    plot_dissipation(w.check, ax=axes[1], title=f"Worst run ({w.family}): ratio {w.ratio:.4g}{at}, gamma = {result.gamma:.4g}")
    tr = w.trajectory
    names, units, _, _ = _names(tr)
    ax = axes[2]
    lo, hi = result.settings.get("region_lo"), result.settings.get("region_hi")
    for i in range(tr.n):
        line, = ax.plot(tr.t, tr.e[:, i], color=f"C{i}", label=_signal_label(names[i], None))
        if lo is not None:
            ax.axhline(lo[i], color=line.get_color(), ls=":", lw=1.0)
            ax.axhline(hi[i], color=line.get_color(), ls=":", lw=1.0,
                       label=f"region bounds of {_signal_label(names[i], None)}")
    unit = units[0] if len(set(units)) == 1 else ""
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"error e [{unit}]" if unit and unit != "-" else "error e")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"Worst run: error (s(0)'Ps(0) = {w.level0:.3g} rho)", fontsize=10)
    ax = axes[3]
    for i in range(tr.omega_dot.shape[1]):
        ax.plot(tr.t, tr.omega_dot[:, i], color=f"C{i}", label=rf"$\dot\omega_{{{i + 1}}}$")
    rate = _rate_unit(_rate_unit(unit)) if unit and unit != "-" else ""
    ax.set_xlabel("t [s]")
    ax.set_ylabel(rf"$\dot\omega$ [{rate}]" if rate else r"$\dot\omega$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(rf"Worst run: disturbance rate, $\int\|\dot\omega\|^2$ = {w.energy:.4g}", fontsize=10)
    return axes
