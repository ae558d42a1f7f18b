"""Performance metrics of a simulated run."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_positive_float
from ..exceptions import InputError


@dataclass(frozen=True, eq=False)
class Metrics:
    """Performance metrics of a run (what :func:`~mimopi.metrics` returns; definitions in docs/simulation.md).

    Attributes
    ----------
    T : float
        Length of the run (s).
    itae : float
        ``(1/T) int_0^T ||e|| dt`` (the paper's ITAE).
    itae_e, itae_e_dot : ndarray (n,)
        Time averages of ``|e_i|`` and ``|de_i/dt|`` (what the paper's figures plot).
    std_e, std_e_dot : ndarray (n,)
        Standard deviations over the last ``last_fraction`` of the run.
    last_fraction : float
    overshoot, overshoot_percent : ndarray (n,)
        How far each ``e_i`` goes past 0 against its initial sign (NaN where ``e_i(0) = 0``).
    settling_time, settle_band : float
        When ``||e||`` enters the band for good (inf: never), and the band.
    final_error, peak_error : float
        ``||e||`` at the end and at its largest.
    s_energy, omega_dot_energy : float
        ``int ||s||^2`` and ``int ||dw/dt||^2``.
    empirical_gain : float
        ``sqrt(s_energy / omega_dot_energy)`` (NaN without disturbance, 0 after a jump of w).
    limit_active : bool

    Examples
    --------
    >>> import mimopi as mp
    >>> m = mp.simulate(mp.examples.uav_guidance(), t_end=2.0).metrics()
    >>> print(m.summary(["chi", "gamma"]))  # doctest: +ELLIPSIS
    final |e|  ...
    ITAE (1/T) int ||e|| ...
    """

    T: float
    itae: float
    itae_e: np.ndarray
    itae_e_dot: np.ndarray
    std_e: np.ndarray
    std_e_dot: np.ndarray
    last_fraction: float
    overshoot: np.ndarray
    overshoot_percent: np.ndarray
    settling_time: float
    settle_band: float
    final_error: float
    peak_error: float
    s_energy: float
    omega_dot_energy: float
    empirical_gain: float
    limit_active: bool

    def to_dict(self):
        """The metrics as a JSON-ready dict, one key per attribute (arrays as lists, NaN and inf as None).

        Returns
        -------
        dict
        """
        from .._io import to_jsonable

        return to_jsonable({k: getattr(self, k) for k in self.__dataclass_fields__})

    def summary(self, state_names=None):
        """The metrics as aligned ``name  value`` lines (what ``mimopi simulate`` prints).

        Parameters
        ----------
        state_names : sequence of str, optional
            Labels of the error components; default ``e1``, ``e2``, ...

        Returns
        -------
        str
        """
        names = state_names or [f"e{i + 1}" for i in range(len(self.itae_e))]

        def vec(a):
            return ", ".join(f"{n}={v:.4g}" for n, v in zip(names, a))

        def overshoot(a):  # undefined for a component that starts at 0: there is no step to overshoot
            return ", ".join(f"{n}={v:.4g}" if np.isfinite(v) else f"{n}: none (starts at 0)" for n, v in zip(names, a))

        if np.isnan(self.settling_time):
            settling = "not defined (e(0) = 0: no step to settle from; give settle_band)"
        elif not np.isfinite(self.settling_time):
            settling = f"never (|e| still above the band {self.settle_band:.3g} at the end)"
        else:
            settling = f"{self.settling_time:.4g} s (band {self.settle_band:.3g})"

        rows = [
            ("final |e|", f"{self.final_error:.4g}"),
            ("ITAE (1/T) int ||e||", f"{self.itae:.4g}"),
            ("ITAE per component", vec(self.itae_e)),
            ("ITAE of de/dt", vec(self.itae_e_dot)),
            (f"std e (last {self.last_fraction:.0%})", vec(self.std_e)),
            (f"std de/dt (last {self.last_fraction:.0%})", vec(self.std_e_dot)),
            ("overshoot", overshoot(self.overshoot)),
            ("settling time", settling),
            ("int ||s||^2", f"{self.s_energy:.4g}"),
            ("int ||dw/dt||^2", f"{self.omega_dot_energy:.4g}"),
            ("empirical gain", f"{self.empirical_gain:.4g}"),
            ("limit active", "yes" if self.limit_active else "no"),
        ]
        w = max(len(k) for k, _ in rows)
        return "\n".join(f"{k.ljust(w)}  {v}" for k, v in rows)


def run_metrics(tr, last_fraction=0.25, settle_band=None, settle_fraction=0.02):
    """:class:`Metrics` of a trajectory (see :func:`mimopi.metrics`)."""
    last_fraction = as_positive_float(last_fraction, "last_fraction")
    if last_fraction > 1:
        raise InputError(f"last_fraction: must be in (0, 1], got {last_fraction}")
    T = float(tr.t[-1] - tr.t[0])
    I = tr.integrals
    itae = float(I["norm_e"][-1] / T)
    itae_e = I["abs_e"][-1] / T
    itae_ed = I["abs_e_dot"][-1] / T
    tail = tr.t >= tr.t[-1] - last_fraction * T
    std_e = np.std(tr.e[tail], axis=0)
    std_ed = np.std(tr.e_dot[tail], axis=0)
    e0 = tr.e[0]
    sign = np.sign(e0)
    past = np.max(-sign * tr.e, axis=0)
    overshoot = np.where(sign != 0, np.maximum(past, 0.0), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        overshoot_pct = np.where(sign != 0, 100.0 * overshoot / np.abs(e0), np.nan)
    norm = np.linalg.norm(tr.e, axis=1)
    if settle_band is None:
        band = as_positive_float(settle_fraction, "settle_fraction") * float(norm[0])
    else:
        band = as_positive_float(settle_band, "settle_band")
    if band > 0:
        outside = np.nonzero(norm > band)[0]
        if outside.size == 0:
            settling = 0.0
        elif outside[-1] == norm.size - 1:
            settling = float("inf")
        else:
            settling = float(tr.t[outside[-1] + 1])
    else:
        settling = float("nan")
    s_energy = float(I["s_sq"][-1])
    w_energy = float(I["omega_dot_sq"][-1])
    if w_energy > 0:
        gain = float(np.sqrt(s_energy / w_energy)) if np.isfinite(w_energy) else 0.0
    else:
        gain = float("nan")
    return Metrics(
        T=T,
        itae=itae,
        itae_e=itae_e,
        itae_e_dot=itae_ed,
        std_e=std_e,
        std_e_dot=std_ed,
        last_fraction=last_fraction,
        overshoot=overshoot,
        overshoot_percent=overshoot_pct,
        settling_time=settling,
        settle_band=band,
        final_error=tr.final_error,
        peak_error=float(norm.max()),
        s_energy=s_energy,
        omega_dot_energy=w_energy,
        empirical_gain=gain,
        limit_active=tr.limit_active,
    )
