"""The falsifier's runs and its worst run."""

from __future__ import annotations

import numpy as np

from ._base import pyplot, rate_unit, signal_label, signal_names
from .trajectory import plot_dissipation

_FAMILY_COLORS = {
    "linear-worst-case": "C0",
    "hinf-sinusoid": "C1",
    "multisine": "C2",
    "pulses": "C4",
    "chirp": "C5",
    "initial-state": "C8",
}


def plot_falsification(result, axes=None):
    """A :class:`~mimopi.FalsificationResult` on 2 x 2 axes.

    Top left: the ratio of every run (one colour per family; excluded runs as grey
    crosses on the bottom edge; verified runs circled) with the running worst and
    the violation line ratio = 1. Top right: the worst run's running sides of the
    inequality. Bottom: the worst run's error inside the region's bounds, and its
    disturbance rate ``dw/dt``.

    Parameters
    ----------
    result : FalsificationResult
    axes : array of 4 Axes, optional
        Default: a new figure.

    Returns
    -------
    ndarray of 4 Axes

    See Also
    --------
    falsify, FalsificationResult.plot

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> from mimopi.examples import linear_plant, lqr_gains
    >>> plant = linear_plant([[-1.0, 0.5], [0.0, -2.0]], np.eye(2))
    >>> K = lqr_gains(plant)
    >>> cert = mp.certify(plant, K, mp.Box([-1, -1], [1, 1]), level="lyapunov")
    >>> res = mp.falsify(plant, K, cert, budget=3, t_end=3.0, n_out=60, verify=1, families=["initial-state"])
    >>> axes = mp.plots.plot_falsification(res)
    >>> len(axes), axes[0].get_yscale()
    (4, 'log')
    """
    plt = pyplot()
    if axes is None:
        fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), layout="constrained")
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
        ax.plot(
            idx[ver], ratios[ver], "o", ms=9, mfc="none", mec="k", mew=1.2, ls="none", label="verified (tight simulate)"
        )
    exc = np.array([not r.valid for r in runs], dtype=bool)
    if exc.any():
        ax.plot(
            idx[exc],
            np.full(int(exc.sum()), floor),
            "x",
            color="0.55",
            ms=5,
            ls="none",
            label=f"excluded ({int(exc.sum())})",
        )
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
    ax.set_title(
        f"Search: {result.n_evaluated} runs, {result.n_valid} valid, {result.n_excluded} excluded; worst ratio {worst}",
        fontsize=10,
    )
    w = result.worst
    if w is None or w.trajectory is None:
        for a in axes[1:]:
            a.text(0.5, 0.5, "no valid verified run", ha="center", va="center", transform=a.transAxes)
            a.set_axis_off()
        return axes
    at = "" if w.ratio_time is None else f" at t = {w.ratio_time:.3g} s"
    plot_dissipation(
        w.check, ax=axes[1], title=f"Worst run ({w.family}): ratio {w.ratio:.4g}{at}, gamma = {result.gamma:.4g}"
    )
    tr = w.trajectory
    names, units, _, _ = signal_names(tr)
    ax = axes[2]
    lo, hi = result.settings.get("region_lo"), result.settings.get("region_hi")
    for i in range(tr.n):
        (line,) = ax.plot(tr.t, tr.e[:, i], color=f"C{i}", label=signal_label(names[i], None))
        if lo is not None:
            ax.axhline(lo[i], color=line.get_color(), ls=":", lw=1.0)
            ax.axhline(
                hi[i], color=line.get_color(), ls=":", lw=1.0, label=f"region bounds of {signal_label(names[i], None)}"
            )
    unit = units[0] if len(set(units)) == 1 else ""
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"error e [{unit}]" if unit and unit != "-" else "error e")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"Worst run: error (s(0)'Ps(0) = {w.level0:.3g} rho)", fontsize=10)
    ax = axes[3]
    for i in range(tr.omega_dot.shape[1]):
        ax.plot(tr.t, tr.omega_dot[:, i], color=f"C{i}", label=rf"$\dot\omega_{{{i + 1}}}$")
    rate = rate_unit(rate_unit(unit)) if unit and unit != "-" else ""
    ax.set_xlabel("t [s]")
    ax.set_ylabel(rf"$\dot\omega$ [{rate}]" if rate else r"$\dot\omega$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(rf"Worst run: disturbance rate, $\int\|\dot\omega\|^2$ = {w.energy:.4g}", fontsize=10)
    return axes
