"""``mimopi reproduce``: the paper's experiments, published numbers beside ours, composed from the report's pieces.

What each file of the report holds is described in ``docs/report.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from ..examples import uav
from ._assembly import report_document, write_report
from ._output import OutputDir
from ._run_info import RunInfo, Stages, versions
from ._table3 import Table3
from .fig1_gamma_maps import GammaMaps
from .fig2_field import FieldWithRuns
from .fig3_performance import WidthVsPerformance
from .fig4_time_curves import TimeCurves
from .fig5_rate_index import RateIndex
from .fig6_tuned_gains import TunedGains


@dataclass(frozen=True)
class ReproduceResult:
    """What :func:`reproduce` wrote: the directory, the file names in order, the stages' times and Table 3's rows."""

    out_dir: str
    files: tuple
    timings: dict
    rows: tuple


def reproduce(out_dir, quick=False, progress=True, stream=None):
    """Run the paper's experiments and write the report into ``out_dir``.

    The experiments of the paper's Section 4 on the UAV guidance plant: Table 3
    three ways (published, ours under the paper's conventions, ours under the
    sound reading of its text) and Figs. 1-5, then K* against mimopi's tuned
    gains (Fig. 6: certified for the plant; the paper's experiment with
    Table 1's actuators), each figure's data beside it as CSV or JSON, put
    together in ``report.md`` and ``report.html``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Created if needed; everything is written here and nowhere else.
    quick : bool
        Coarser grids and shorter simulations (a smoke run: about half the time).
    progress : bool
        One line on ``stream`` when each stage starts and when it ends.
    stream : file-like, optional
        Where the progress lines go; default ``sys.stderr``.

    Returns
    -------
    ReproduceResult
        ``out_dir``, ``files`` (the names written, in order), ``timings``
        (seconds per stage, then ``"total"``) and ``rows`` (Table 3, one row
        per epsilon of the paper).

    Raises
    ------
    InputError
        ``out_dir`` exists and is not a directory, or cannot be created or
        written (checked before any work).

    See Also
    --------
    certify, pointwise_index, simulate

    Examples
    --------
    A quick run takes several seconds (so the documentation tests skip it; the
    report's own tests run it):

    >>> import mimopi as mp
    >>> result = mp.reproduce("mimopi-report", quick=True, progress=False)  # doctest: +SKIP
    >>> len(result.files), result.files[-2:]  # doctest: +SKIP
    (20, ('report.md', 'report.html'))

    A directory that cannot be made is refused before any work:

    >>> try:
    ...     mp.reproduce(mp.__file__, progress=False)
    ... except mp.InputError as exc:
    ...     print(str(exc).split(":")[0])
    out_dir
    """
    with OutputDir(out_dir) as out:  # checked and locked before any work; swapped in as a set at the end
        t_start = time.perf_counter()
        stages = Stages(stream, progress)
        plant = uav.uav_guidance()
        with stages.stage("Table 3 (three ways)"):
            table = Table3.compute(plant)
            table.write(out)
        with stages.stage("Fig. 1 (gamma over nested boxes)"):
            fig1 = GammaMaps.compute(plant, quick)
            fig1.write(out)
        with stages.stage("Fig. 2 (L_K*(e) with zero line and trajectories)"):
            fig2 = FieldWithRuns.compute(plant, quick)
            fig2.write(out)
        with stages.stage("Fig. 4 and Fig. 3 (time responses and metrics of the six K)"):
            fig4 = TimeCurves.compute(plant, quick)
            fig4.write(out)
            fig3 = WidthVsPerformance.compute(table.rows, fig4.metrics, quick)
            fig3.write(out)
        with stages.stage("Fig. 5 (R_K against gamma and W_K)"):
            fig5 = RateIndex.compute(table.rows)
            fig5.write(out)
        with stages.stage("Fig. 6 and the tuned gains (K* against tuned gains, model and plant scope)"):
            fig6 = TunedGains.compute(plant, quick)
            fig6.write(out)
        run_info = RunInfo({**stages.timings, "total": time.perf_counter() - t_start}, versions(), quick)
        run_info.write(out)
        with stages.stage("report"):
            write_report(out, report_document(table, (fig1, fig2, fig4, fig3, fig5, fig6), run_info))
    return ReproduceResult(out_dir=out.path, files=tuple(out.files), timings=run_info.timings, rows=table.rows)
