"""Fig. 5: the prior work's rate index R_K against gamma_K(Omega_i) (certified values only) and against W_K."""

from __future__ import annotations

from dataclasses import dataclass

from .._plots._base import pyplot
from ._paper import REGION_COLORS, REGION_NAMES, TABLE_EPSILONS
from ._piece import FigurePiece


def _draw_gamma_panel(ax, rows):
    omitted = []
    for name in REGION_NAMES:
        certified = [r for r in rows if r.regions[name].paper_code_certified]
        omitted += [f"ε={r.eps:g} on {name}" for r in rows if not r.regions[name].paper_code_certified]
        pts = sorted((r.R_K, r.regions[name].paper_code_value) for r in certified)
        ax.plot(*zip(*pts), "o-", color=REGION_COLORS[name], label=rf"$\gamma_K(\Omega_{name[-1]})$")
    ax.set_xlabel(r"$R_K$ [1/s]")
    ax.set_ylabel(r"$\gamma_K(\Omega_i)$ (paper-code convention)")
    ax.set_yscale("log")
    ax.set_title(
        r"(a) $R_K$ vs $\gamma_K(\Omega_i)$" + (f"  [omitted, not certified: {', '.join(omitted)}]" if omitted else ""),
        fontsize=9,
    )
    ax.legend()
    ax.grid(alpha=0.3)
    _eps_axis(ax, rows)


def _eps_axis(ax, rows):
    """The epsilon of each gain on a second x axis at the top (each R_K belongs to one epsilon)."""
    pts = sorted((r.R_K, r.eps) for r in rows)
    top = ax.secondary_xaxis("top")
    top.set_xticks([R for R, _ in pts], [f"{e:g}" for _, e in pts], fontsize=8)
    top.set_xlabel(r"$\varepsilon$ of $K = K_0 - \varepsilon [I, I]$", fontsize=8)


def _draw_width_panel(ax, rows):
    pts = sorted((r.R_K, r.W_K_paper_code, r.eps) for r in rows)
    ax.plot([p[0] for p in pts], [p[1] for p in pts], "s-", color="C0", label=r"$W_K$ (paper-code rule)")
    ptt = sorted((r.R_K, r.W_K_theorem) for r in rows)
    ax.plot(*zip(*ptt), "d--", color="C1", label=r"$W_K$ (theorem rule, width of $\{\mathcal{L}_K<0\}$)")
    for R, W, eps in pts:
        ax.annotate(rf"$\varepsilon$={eps:g}", (R, W), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlabel(r"$R_K$ [1/s]")
    ax.set_ylabel(r"$W_K$ along $e_\gamma$ [rad]")
    ax.set_title(r"(b) $R_K$ vs $W_K$", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)


def rate_index_csv(rows):
    lines = ["eps,R_K,W_K_paper_code,W_K_theorem," + ",".join(f"gamma_{n}_paper_code" for n in REGION_NAMES)]
    for r in rows:
        gam = [g.paper_code_value if g.paper_code_certified else None for g in (r.regions[n] for n in REGION_NAMES)]
        vals = [r.eps, r.R_K, r.W_K_paper_code, r.W_K_theorem] + gam
        lines.append(",".join("" if v is None else f"{v:.10g}" for v in vals))
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class RateIndex(FigurePiece):
    """The rows of Table 3 for its six gains, seen from R_K."""

    rows: tuple

    IMAGES = (("fig5_rk.png", "Fig. 5: R_K against γ_K(Ω_i) (certified values only) and against W_K."),)

    @classmethod
    def compute(cls, table_rows):
        return cls(tuple(r for r in table_rows if r.eps in TABLE_EPSILONS))

    def draw(self):
        fig, (a, b) = pyplot().subplots(1, 2, figsize=(12, 4.8), layout="constrained")
        _draw_gamma_panel(a, self.rows)
        _draw_width_panel(b, self.rows)
        fig.suptitle(
            r"Fig. 5: the prior work's rate index $R_K$ against the dissipativity indices "
            r"$\gamma_K$ and $W_K$",
            fontsize=11,
        )
        return fig

    def write(self, out):
        out.figure(self.IMAGES[0][0], self.draw())
        out.text("fig5_rk.csv", rate_index_csv(self.rows))
