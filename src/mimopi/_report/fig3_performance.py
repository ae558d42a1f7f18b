"""Fig. 3: the dissipativity-domain width W_K against the ITAE and the standard deviations of the six runs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._plots._base import pyplot
from ._document import fmt_number
from ._piece import FigurePiece

#: Per panel: the Metrics attribute, the y label, the two components' names, the title.
PANELS = (
    ("itae_e", r"ITAE of $e_i$ [rad]", (r"e_\chi", r"e_\gamma"), "(a) $W_K$ vs ITAE of $e$"),
    ("itae_e_dot", r"ITAE of $\dot e_i$ [rad/s]", (r"\dot e_\chi", r"\dot e_\gamma"), r"(b) $W_K$ vs ITAE of $\dot e$"),
    ("std_e", r"std of $e_i$, last 25 % [rad]", (r"e_\chi", r"e_\gamma"), "(c) $W_K$ vs std of $e$"),
    (
        "std_e_dot",
        r"std of $\dot e_i$, last 25 % [rad/s]",
        (r"\dot e_\chi", r"\dot e_\gamma"),
        r"(d) $W_K$ vs std of $\dot e$",
    ),
)


def spearman(x, y):
    """The rank correlation of ``x`` and ``y`` (no ties)."""
    rx = np.argsort(np.argsort(x)).astype(float)
    ry = np.argsort(np.argsort(y)).astype(float)
    return float(np.corrcoef(rx, ry)[0, 1])


def label_offsets(x, close=0.06):
    """Per point (x sorted), the offset and alignment of its label: above right, except for two points
    within ``close`` of the x range of each other, whose labels spread outwards (above left, below right)."""
    span = max(float(np.ptp(x)), 1e-12)
    near = [b - a < close * span for a, b in zip(x[:-1], x[1:])]
    out = []
    for i in range(len(x)):
        if i + 1 < len(x) and near[i]:
            out.append(((-3, 4), "right"))
        elif i > 0 and near[i - 1]:
            out.append(((4, -11), "left"))
        else:
            out.append(((3, 4), "left"))
    return out


def _panel(ax, x, eps_list, run_metrics, attr, ylabel, comps, title):
    for c, name in enumerate(comps):
        y = [getattr(run_metrics[e], attr)[c] for e in eps_list]
        ax.plot(x, y, "o-" if c == 0 else "s--", color=f"C{c}", label=f"${name}$")
    for xi, e, (offset, ha) in zip(x, eps_list, label_offsets(x)):
        ax.annotate(
            rf"$\varepsilon$={e:g}",
            (xi, getattr(run_metrics[e], attr)[0]),
            textcoords="offset points",
            xytext=offset,
            ha=ha,
            fontsize=7,
        )
    ax.set_xlabel(r"$W_K$ [rad] (paper-code rule)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if attr.startswith("std"):
        ax.set_yscale("log")


def draw_width_vs_performance(width, run_metrics):
    """Four panels: W_K (``width`` by epsilon) against each metric's two components."""
    fig, axes = pyplot().subplots(2, 2, figsize=(11, 7.6))
    eps_list = sorted(run_metrics, key=lambda e: width[e])
    x = [width[e] for e in eps_list]
    for ax, panel in zip(axes.ravel(), PANELS):
        _panel(ax, x, eps_list, run_metrics, *panel)
    fig.suptitle("Fig. 3: dissipativity-domain width against tracking performance (paper set-up)", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return fig


def metrics_csv(width, run_metrics):
    head = [
        "eps",
        "W_K_paper_code",
        "itae",
        "itae_e_chi",
        "itae_e_gamma",
        "itae_e_dot_chi",
        "itae_e_dot_gamma",
        "std_e_chi",
        "std_e_gamma",
        "std_e_dot_chi",
        "std_e_dot_gamma",
        "final_error",
    ]
    lines = [",".join(head)]
    for eps, m in run_metrics.items():
        vals = [eps, width[eps], m.itae, *m.itae_e, *m.itae_e_dot, *m.std_e, *m.std_e_dot, m.final_error]
        lines.append(",".join(f"{v:.10g}" for v in vals))
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class WidthVsPerformance(FigurePiece):
    """W_K (paper-code rule, by epsilon) beside the metrics of the runs of :class:`TimeCurves`."""

    width: dict
    run_metrics: dict
    quick: bool

    IMAGES = (
        (
            "fig3_width_vs_performance.png",
            "Fig. 3: W_K against the ITAE and the standard deviation (last 25 %) of e and ė for the six K.",
        ),
    )

    @classmethod
    def compute(cls, table_rows, run_metrics, quick):
        return cls({r.eps: r.W_K_paper_code for r in table_rows}, run_metrics, quick)

    def write(self, out):
        out.figure(self.IMAGES[0][0], draw_width_vs_performance(self.width, self.run_metrics))
        out.text("fig3_metrics.csv", metrics_csv(self.width, self.run_metrics))

    def add_notes(self, doc):
        W = self.width
        header = ["ε", "W_K (paper-code)", "ITAE (1/T)∫‖e‖", "ITAE e_χ", "ITAE e_γ", "std e_χ", "std e_γ", "‖e(T)‖"]
        body = [
            [
                f"{eps:g}",
                fmt_number(W[eps], 2),
                f"{m.itae:.4f}",
                f"{m.itae_e[0]:.4f}",
                f"{m.itae_e[1]:.4f}",
                f"{m.std_e[0]:.2e}",
                f"{m.std_e[1]:.2e}",
                f"{m.final_error:.4f}",
            ]
            for eps, m in self.run_metrics.items()
        ]
        doc.table(
            header,
            body,
            caption="Simulation metrics behind Figs. 3 and 4 (paper set-up: magnitude saturation "
            "only, no anti-windup, RK45 rtol 1e-3, integrator starting at 0).",
        )
        rho = spearman([W[e] for e in self.run_metrics], [m.itae for m in self.run_metrics.values()])
        doc.p(
            f"Rank correlation (Spearman) between W_K and the ITAE over these six runs: {rho:+.2f}."
            + ("" if self.quick else self._against_the_paper())
        )

    def _against_the_paper(self):
        """The paper's claim (on its 40 s runs, so not for the quick run's): the wider W_K, the smaller the ITAE."""
        itae = {eps: m.itae for eps, m in self.run_metrics.items()}
        best = min(itae, key=itae.get)
        rest = sorted(e for e in itae if e > best)
        if best != min(itae) or not rest or spearman([self.width[e] for e in rest], [itae[e] for e in rest]) >= 0:
            return ""
        return (
            f" The paper reports a strong negative correlation; here it holds for ε ≥ {_signed(rest[0])}, while "
            f"ε = {_signed(best)} (W_K = {self.width[best]:.2f}) has the smallest ITAE of all."
        )


def _signed(x):
    return f"{x:g}".replace("-", "−")
