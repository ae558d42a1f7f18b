"""Fig. 1: gamma_K over the nested boxes through each point, six gains on one colour scale, both conventions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._certify import certify
from .._plots._base import pyplot
from ..examples import uav
from ._nested_boxes import gamma_map, symmetric_axis
from ._paper import REGION_COLORS, REGION_NAMES, TABLE_EPSILONS, eps_key, gains, printed_row
from ._piece import FigurePiece

#: Half-widths per axis of the nested boxes (the quick run's, then the full run's).
QUICK_POINTS, FULL_POINTS = 36, 141


def _mirrored(G):
    """The map of the upper-right quadrant unfolded onto the whole symmetric grid."""
    full = np.concatenate([G[:0:-1], G], axis=0)
    return np.concatenate([full[:, :0:-1], full], axis=1)


#: Labelled contour levels of gamma: differences inside the boxes are read off them, not only off the colours.
CONTOUR_LEVELS = (3, 5, 10, 20, 50, 100)


def _colour_range(maps, box_gammas):
    """``(vmin, vmax)``: vmax a little above the largest certified gamma_K(Omega_i) of the panels.

    gamma grows without bound towards the edge of the certified band; a scale reaching those values
    would leave the boxes, where the comparison is made, in two shades. Larger values show as the
    colour bar's "over" colour.
    """
    finite = np.concatenate([m[np.isfinite(m)] for m in maps.values()])
    vmin = max(float(finite.min()), 1e-3)
    boxes = [g for per_box in box_gammas.values() for g in per_box.values() if g is not None]
    vmax = 1.25 * max(boxes) if boxes else float(finite.max())
    return vmin, max(vmax, 1.01 * vmin)


def _label_corners(ax, box_gammas):
    """gamma_K(Omega_i) (the certified value of the whole box, as in Table 3) at each box's corner."""
    for name in REGION_NAMES:
        g = box_gammas.get(name)
        corner = uav.REGIONS[name].hi
        ax.annotate(
            "n.c." if g is None else f"{g:.3g}",
            corner,
            xytext=(2, 2),
            textcoords="offset points",
            fontsize=7,
            color=REGION_COLORS[name],
            fontweight="bold",
            bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.75},
        )


def draw_gamma_maps(maps, half_x, half_y, convention, box_gammas):
    """Six panels of gamma_K(Omega(e)) on one shared (log) colour scale, with the four boxes and their gamma."""
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Patch, Rectangle

    plt = pyplot()
    vmin, vmax = _colour_range(maps, box_gammas)
    norm = LogNorm(vmin=vmin, vmax=vmax)
    X, Y = symmetric_axis(half_x), symmetric_axis(half_y)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.2), sharex=True, sharey=True)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.82", over="#fde9a9")
    mesh = None
    for ax, (eps, G) in zip(axes.ravel(), maps.items()):
        Z = np.ma.masked_invalid(_mirrored(G)).T
        mesh = ax.pcolormesh(X, Y, Z, norm=norm, cmap=cmap, shading="nearest")
        levels = [v for v in CONTOUR_LEVELS if vmin < v < vmax]
        if levels and np.isfinite(G).sum() > 4:
            cs = ax.contour(X, Y, Z, levels=levels, colors="w", linewidths=0.6, alpha=0.8)
            ax.clabel(cs, fmt="%g", fontsize=6, inline=True)
        for name in REGION_NAMES:
            box = uav.REGIONS[name]
            ax.add_patch(Rectangle(box.lo, *(box.hi - box.lo), fill=False, ec=REGION_COLORS[name], lw=1.6, label=name))
        _label_corners(ax, box_gammas[eps])
        ax.plot([0], [0], "k+", ms=8)
        ax.set_title(rf"$\varepsilon$ = {eps:g} ({printed_row(eps)})", fontsize=10)
    for ax in axes[-1]:
        ax.set_xlabel(r"$e_\chi$ [rad]")
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$e_\gamma$ [rad]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    handles += [Patch(color="0.82"), Patch(color="#fde9a9")]
    labels += ["not certified ($\\mathcal{L}_K \\geq 0$)", f"$\\gamma_K > {vmax:.3g}$ (beyond the colour scale)"]
    fig.legend(handles, labels, loc="lower center", ncol=6, fontsize=9, frameon=False)
    fig.subplots_adjust(left=0.06, right=0.86, bottom=0.13, top=0.9, wspace=0.08, hspace=0.22)
    cax = fig.add_axes([0.88, 0.16, 0.014, 0.7])
    cb = fig.colorbar(mesh, cax=cax, extend="max")
    cb.set_label(r"$\gamma_K(\Omega(e))$, box $|e_\chi| \leq |x|$, $|e_\gamma| \leq |y|$ (shared log scale)")
    fig.suptitle(
        rf"Fig. 1: $\gamma_K$ over the nested boxes through each point, K = K$_0$ $-\ \varepsilon$[I, I] "
        rf"({convention} convention); numbers: $\gamma_K(\Omega_i)$ of each box",
        fontsize=11,
    )
    return fig


@dataclass(frozen=True)
class GammaMaps(FigurePiece):
    """gamma_K(Omega(e)) per gain of Table 3 under both conventions: two figures and one JSON file."""

    half_x: np.ndarray
    half_y: np.ndarray
    paper_code: dict
    theorem: dict
    box_gammas: dict

    IMAGES = (
        (
            "fig1_gamma_maps.png",
            "Fig. 1: γ_K over the nested boxes through each point (paper-code), the four "
            "regions Ω1–Ω4 drawn with γ_K(Ω_i) at their corners, labelled contours, one shared log "
            "colour scale up to 1.25 × the largest certified γ_K(Ω_i) (pale yellow above it); grey = not certified.",
        ),
        ("fig1_gamma_maps_theorem.png", "Fig. 1 (sound): the same under the theorem convention, same scale rule."),
    )

    @classmethod
    def compute(cls, plant, quick):
        n = QUICK_POINTS if quick else FULL_POINTS
        half_x, half_y = np.linspace(0, np.pi / 3, n), np.linspace(0, np.pi / 6, n)

        def maps(convention):
            return {eps: gamma_map(plant, gains(eps), half_x, half_y, convention)[0] for eps in TABLE_EPSILONS}

        def boxes(convention):
            return {
                eps: {
                    name: certify(plant, gains(eps), uav.REGIONS[name], convention=convention).gamma
                    for name in REGION_NAMES
                }
                for eps in TABLE_EPSILONS
            }

        return cls(
            half_x,
            half_y,
            maps("paper-code"),
            maps("theorem"),
            {"paper-code": boxes("paper-code"), "theorem": boxes("theorem")},
        )

    def write(self, out):
        out.figure(
            self.IMAGES[0][0],
            draw_gamma_maps(self.paper_code, self.half_x, self.half_y, "paper-code", self.box_gammas["paper-code"]),
        )
        out.figure(
            self.IMAGES[1][0],
            draw_gamma_maps(self.theorem, self.half_x, self.half_y, "theorem", self.box_gammas["theorem"]),
        )
        out.json(
            "fig1_gamma_maps.json",
            {
                "half_width_e_chi": self.half_x,
                "half_width_e_gamma": self.half_y,
                "note": "gamma of the box [-x, x] x [-y, y]; null = not certified (L_K >= 0)",
                "paper_code": {eps_key(k): v for k, v in self.paper_code.items()},
                "theorem": {eps_key(k): v for k, v in self.theorem.items()},
            },
        )
