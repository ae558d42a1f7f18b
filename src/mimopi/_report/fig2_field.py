"""Fig. 2: L_K*(e) on the paper's grid with its zero line, the origin and the four runs of the paper set-up."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._indices import pointwise_index
from .._plots._base import pyplot
from .._plots.trajectory import plot_phase_portrait
from ..examples import uav
from ._paper import paper_run, pi_fraction
from ._piece import FigurePiece

#: The quick run's coarser background grid for the phase portrait (the full run's is the plot's default).
QUICK_GRID = (np.arange(-1.1, 1.1 + 1e-9, 0.1), np.arange(-0.6, 0.6 + 1e-9, 0.04))


def paper_trajectories(plant, t_end):
    """``(label, Trajectory)`` of the four runs of Fig. 2 under K* (paper set-up)."""
    runs = []
    for chi0, gam0 in uav.PAPER_INITIAL_ATTITUDES:
        e0 = uav.paper_initial_error(chi0, gam0)
        # on error axes, the run is named by its error e(0) = x_c - x(0); the attitude it starts from follows
        label = (
            rf"$e(0)$ = ({pi_fraction(e0[0])}, {pi_fraction(e0[1])}): "
            rf"$\chi(0)$ = {pi_fraction(chi0)}, $\gamma(0)$ = {pi_fraction(gam0)}"
        )
        runs.append((label, paper_run(plant, uav.K_STAR, e0, t_end, label=label)))
    return tuple(runs)


def trajectories_csv(trajectories):
    lines = ["run,t,e_chi,e_gamma"]
    for i, (_, traj) in enumerate(trajectories):
        lines += [f"{i},{t:.6g},{a:.8g},{b:.8g}" for t, (a, b) in zip(traj.t, traj.e)]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class FieldWithRuns(FigurePiece):
    """L_K*(e) (paper-code) on the paper's heatmap grid and the four runs of Fig. 2."""

    field: object
    trajectories: tuple
    quick: bool

    IMAGES = (
        (
            "fig2_field.png",
            "Fig. 2: L_K*(e) (paper-code M_K) over the paper's grid, extended to the starting "
            "points, with the zero line, the origin and the four trajectories of the paper "
            "set-up.",
        ),
    )

    @classmethod
    def compute(cls, plant, quick):
        axes = uav.HEATMAP_AXES if not quick else (uav.HEATMAP_AXES[0][::4], uav.HEATMAP_AXES[1][::4])
        field = pointwise_index(plant, uav.K_STAR, axes, convention="paper-code")
        return cls(field, paper_trajectories(plant, 10.0 if quick else 40.0), quick)

    def draw(self):
        fig, ax = pyplot().subplots(figsize=(9.5, 7), layout="constrained")
        plot_phase_portrait(
            [t for _, t in self.trajectories],
            ax=ax,
            convention="paper-code",
            grid=QUICK_GRID if self.quick else None,
            title=r"Fig. 2: $\mathcal{L}_{K^*}(e)$ with its zero line and four error trajectories (paper set-up)",
        )
        # the legend below the axes: inside, it covers the zero line and the starting points
        legend = ax.get_legend()
        handles, labels = legend.legend_handles, [t.get_text() for t in legend.get_texts()]
        legend.remove()
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8, frameon=False)
        return fig

    def write(self, out):
        self.field.to_csv(out.file("fig2_field.csv"))
        out.text("fig2_trajectories.csv", trajectories_csv(self.trajectories))
        out.figure(self.IMAGES[0][0], self.draw())
