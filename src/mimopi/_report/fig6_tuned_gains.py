"""Fig. 6 and the tuned-gains table: K* against mimopi's tuned gains, certified for the model and for the plant.

The tuned gains are precomputed (``data/tuned_gains.json``: the model-scope optima of docs/tuning.md and the
plant-scope optimum of docs/tuning_plant_table.py) and re-certified here, so the report stays fast. Each gain is
run in the paper's own experiment with the actuators of Table 1 (magnitude and rate limits, back-calculation
anti-windup, the paper's disturbance, integrator from 0 as in the paper) and certified at every level on Omega1
for the model (J_u frozen at u_ref) and, at the lmi level, for the plant with its actuators (input box phi +-15
deg, n_z in [0.8, 1.2], wind-like amplitude |d_i| <= 0.02).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np

from .._certify import certify
from .._gains import PIGains
from .._simulation import metrics, simulate
from .._tuning._plant_scope import plant_scope_front
from ..examples import uav
from ._document import fmt_number
from ._paper import TABLE_EPSILONS, gains
from ._piece import FigurePiece

DEG = np.pi / 180
#: The plant-scope set-up of docs/levels.md and docs/tuning.md: Omega1, J_u over this input box, |d_i| <= 0.02.
U_BOX = ([-15 * DEG, 0.8], [15 * DEG, 1.2])
AMPLITUDE = 0.02
MODEL_LEVELS = ("paper", "lyapunov", "lmi")
PLANT_LEVEL = "lmi"


def tuned_gains():
    """``{label: (PIGains, problem it solves)}`` of ``data/tuned_gains.json``, K* first."""
    path = os.path.join(os.path.dirname(__file__), "data", "tuned_gains.json")
    with open(path, encoding="utf-8") as fh:
        data = json.load(fh)
    out = {"K* (eq. K2)": (uav.K_STAR, "the paper's: smallest attractor index I_K (prior work)")}
    for row in data["gains"]:
        out[row["label"]] = (PIGains(row["KP"], row["KI"]), row["problem"])
    return out


def plant_region():
    return uav.REGIONS["Omega1"].with_u_box(U_BOX).with_w_box(([-AMPLITUDE] * 2, [AMPLITUDE] * 2))


def experiment(plant, K, t_end):
    """The paper's run with Table 1's actuators: e(0) = (-pi/3, -pi/6), its disturbance, back-calculation."""
    return simulate(plant, K, uav.paper_initial_error(), t_end, limits="plant", anti_windup="back-calculation",
                    u_int0=None, dt=0.05)  # fmt: skip


def _why(reason):
    """The short form of a certificate's reason for "not certified"."""
    if "but not for the plant:" in reason:
        return "not for the plant: " + reason.split("but not for the plant:")[-1].strip()[:90]
    return reason.split(": ")[0][:90]


def _cell(feasible, gamma, reason):
    """gamma, or "not certified (why)"."""
    return fmt_number(gamma, 4) if feasible else f"not certified ({_why(reason)})"


@dataclass(frozen=True)
class TunedGains(FigurePiece):
    """K* and the tuned gains: the paper's experiment with Table 1's actuators and each gain's certificates."""

    rows: tuple
    front: object
    quick: bool

    IMAGES = (
        (
            "fig6_plant_front.png",
            "Fig. 6 (mimopi): gains certified for the plant (UAV, Omega1, lmi level, |d| ≤ 0.02, φ ±15°, "
            "n_z ∈ [0.8, 1.2]): plant-scope γ against the energy admitted from rest, for K*, the ε gains of "
            "Table 3 and the tuned gains; the Pareto front in red.",
        ),
    )

    @classmethod
    def compute(cls, plant, quick):
        t_end = 10.0 if quick else 40.0
        tuned = tuned_gains()
        named = {label: K for label, (K, _) in tuned.items()}
        if not quick:  # the quick run certifies the tuned gains only
            named.update({f"ε={e:g}": gains(e) for e in TABLE_EPSILONS if e != 0.0})
        front = plant_scope_front(plant, plant_region(), named, level=PLANT_LEVEL)
        plant_rows = dict(zip(front.labels, front.rows()))
        rows = []
        for label, (K, problem) in tuned.items():
            m = metrics(experiment(plant, K, t_end))
            model = {lvl: certify(plant, K, uav.REGIONS["Omega1"], level=lvl, scope="model") for lvl in MODEL_LEVELS}
            rows.append({"label": label, "problem": problem, "K": K, "itae": m.itae, "final_error": m.final_error,
                         "model": model, "plant": plant_rows[label]})  # fmt: skip
        return cls(tuple(rows), front, quick)

    def write(self, out):
        fig = self.front.plot(title="UAV, Omega1, lmi level, for the plant: |d| ≤ 0.02, φ ±15°, n_z ∈ [0.8, 1.2]")
        out.figure(self.IMAGES[0][0], fig)
        out.json("fig6_plant_front.json", {"region": self.front.region.to_dict(), "rows": self.front.rows()})
        out.text("tuned_gains.csv", self.csv())

    def csv(self):
        head = ["label", "itae", "final_error"]
        head += [f"gamma_{lvl}_model" for lvl in MODEL_LEVELS] + ["gamma_lmi_plant", "energy_from_rest_plant"]
        lines = [",".join(head)]
        for r in self.rows:
            model = [r["model"][lvl].gamma if r["model"][lvl].feasible else None for lvl in MODEL_LEVELS]
            vals = [r["itae"], r["final_error"], *model, r["plant"]["gamma"], r["plant"]["energy"]]
            cells = ["" if v is None else f"{v:.10g}" for v in vals]
            lines.append(",".join([f'"{r["label"]}"', *cells]))
        return "\n".join(lines) + "\n"

    def add_notes(self, doc):
        header = ["gains", "problem it solves", "ITAE (1/T)∫‖e‖", "‖e(T)‖"]
        header += [f"γ {lvl} (model)" for lvl in MODEL_LEVELS] + ["γ lmi (plant)", "energy from rest (plant)"]
        body = []
        for r in self.rows:
            pc = r["plant"]
            energy = f"{pc['energy']:.3g}" if pc["certified"] else ""
            cells = [_cell(c.feasible, c.gamma, c.reason) for c in (r["model"][lvl] for lvl in MODEL_LEVELS)]
            cells += [_cell(pc["certified"], pc["gamma"], pc["reason"]), energy]
            body.append([r["label"], r["problem"], f"{r['itae']:.4f}", f"{r['final_error']:.4f}", *cells])
        doc.table(
            header,
            body,
            caption="K* against mimopi's tuned gains in the paper's experiment with Table 1's actuators "
            "(magnitude and rate limits, back-calculation anti-windup, the paper's disturbance 0.1 (sin 0.15t, "
            "cos 0.15t), e(0) = (−π/3, −π/6), integrator from 0). Certificates on Omega1: model = J_u frozen at "
            "u_ref (not a statement about the aircraft); plant = the lmi certificate closed for the plant with "
            "|d_i| ≤ 0.02 and J_u over φ ±15°, n_z ∈ [0.8, 1.2] (the paper's amplitude 0.1 is outside that "
            "w_box, so no plant-scope certificate covers the paper's run itself).",
        )


__all__ = ["TunedGains", "tuned_gains", "plant_region", "experiment"]
