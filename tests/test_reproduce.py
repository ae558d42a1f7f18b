import csv
import doctest
import json
import os

import pytest

import mimopi
from mimopi._report._paper import REGION_NAMES
from mimopi._report._reproduce import ReproduceResult
from mimopi._report._table3 import table3
from mimopi.cli import main
from mimopi.examples import K_STAR, uav_guidance
from mimopi.exceptions import PlantCodeError, SolverError


@pytest.fixture(scope="module")
def rows():
    return table3()


def test_reproduced_table3_equals_published(rows, table3):
    by_eps = {f"{r.eps:g}": r for r in rows}
    for key, published in table3["gamma_K"].items():
        for name, value in zip(REGION_NAMES, published):
            assert round(by_eps[key].regions[name].paper_code_value, 2) == value, (key, name)
    for key, value in table3["W_K"].items():
        assert round(by_eps[key].W_K_paper_code, 2) == value
    # R_K to the printed 4 digits, except eps = 0.5: 0.362546 against a printed 0.3626 (the paper's K0 is printed
    # to 4 digits, so its R_K's 4th digit is not reproducible; see test_indices).
    for key, value in table3["R_K"].items():
        if key == "0.5":
            assert abs(by_eps[key].R_K - value) <= 1e-4
        else:
            assert round(by_eps[key].R_K, 4) == value, key


def test_sound_column_never_has_gamma_without_certificate(rows):
    for r in rows:
        for name in REGION_NAMES:
            g = r.regions[name]
            if g.theorem_L >= 0:
                assert g.theorem_gamma is None
            else:
                assert g.theorem_gamma > 0


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """The examples of ``mimopi.reproduce``, which the documentation tests skip (too slow there), run here."""
    cwd = tmp_path_factory.mktemp("reproduce")
    (test,) = doctest.DocTestFinder().find(mimopi.reproduce, "reproduce", module=False, globs={})
    assert any(ex.options.get(doctest.SKIP) for ex in test.examples)
    for ex in test.examples:
        ex.options.pop(doctest.SKIP, None)
    runner, report = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE), []
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(cwd)
        runner.run(test, out=report.append)
    assert runner.failures == 0, "".join(report)
    return cwd / "mimopi-report"


def test_cli_runs_reproduce_and_says_what_it_wrote(tmp_path, monkeypatch, capsys):
    calls = []

    def fake(out_dir, quick, progress):
        calls.append((out_dir, quick, progress))
        return ReproduceResult(out_dir=out_dir, files=("table3.json", "report.md"), timings={"total": 1.25}, rows=())

    monkeypatch.setattr("mimopi.cli.reproduce.reproduce", fake)
    out = tmp_path / "new"
    assert main(["reproduce", "--out", str(out), "--quick", "--quiet"]) == 0
    assert calls == [(str(out), True, False)] and out.is_dir()
    assert capsys.readouterr().out == f"wrote 2 files to {out} in 1.2 s; open report.html\n"


@pytest.mark.parametrize("exc,code", [(PlantCodeError("plant 'uav': f raised"), 2), (SolverError("lmi: failed"), 1)])
def test_cli_keeps_the_class_of_an_error_during_the_run(tmp_path, monkeypatch, capsys, exc, code):
    def fail(*args, **kwargs):
        raise exc

    monkeypatch.setattr("mimopi.cli.reproduce.reproduce", fail)
    assert main(["reproduce", "--out", str(tmp_path), "--quiet"]) == code
    assert capsys.readouterr().err == f"mimopi: error: {exc}\n"  # not renamed to --out


def test_quick_run_writes_every_file_and_they_parse(quick_run):
    names = set(os.listdir(quick_run))
    expected = {
        "report.md",
        "report.html",
        "table3.json",
        "table3.csv",
        "fig1_gamma_maps.png",
        "fig1_gamma_maps.json",
        "fig1_gamma_maps_theorem.png",
        "fig2_field.png",
        "fig2_field.csv",
        "fig2_trajectories.csv",
        "fig3_metrics.csv",
        "fig3_width_vs_performance.png",
        "fig4_time_curves.png",
        "fig4_time_curves.csv",
        "fig5_rk.png",
        "fig5_rk.csv",
        "fig6_plant_front.png",
        "fig6_plant_front.json",
        "tuned_gains.csv",
        "run.json",
    }
    assert names == expected  # and nothing else: no temporary file left either
    for name in names:
        path = quick_run / name
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        elif name.endswith(".json"):
            json.loads(path.read_text())
        elif name.endswith(".csv"):
            rows = list(csv.reader(path.open()))
            assert len(rows) > 1 and all(len(r) == len(rows[0]) for r in rows)
    html = (quick_run / "report.html").read_text()
    for name in names:
        if name.endswith(".png"):
            assert f'src="{name}"' in html


def test_report_mentions_every_published_value(quick_run, table3):
    text = (quick_run / "report.md").read_text()
    html = (quick_run / "report.html").read_text()
    for doc in (text, html):
        for values in table3["gamma_K"].values():
            for v in values:
                assert f"{v:.2f}" in doc
        for v in table3["W_K"].values():
            assert f"{v:.2f}" in doc
        for v in table3["R_K"].values():
            assert f"{v:.4f}" in doc
        assert "not certified" in doc and "not a certificate" in doc


def test_unwritable_out_dir_is_exit_2(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["reproduce", "--out", str(target), "--quick", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--out:" in err and "not a directory" in err and len(err.strip().splitlines()) == 1
    if os.geteuid() != 0:  # root can write anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        assert main(["reproduce", "--out", str(ro), "--quick", "--quiet"]) == 2
        assert "not writable" in capsys.readouterr().err


def test_tighter_levels_in_the_table_are_ordered(rows):
    for r in rows:
        for name in REGION_NAMES:
            g = r.regions[name]
            if g.theorem_gamma is not None:
                assert g.lyapunov_gamma is not None and g.lyapunov_gamma <= g.theorem_gamma * (1 + 1e-9)
            if g.lyapunov_gamma is not None:
                assert g.lmi_gamma is not None and g.lmi_gamma <= g.lyapunov_gamma * (1 + 1e-9)
    # the paper level cannot certify eps = 0.8 on Omega1; the tighter levels can
    g = next(r for r in rows if r.eps == 0.8).regions["Omega1"]
    assert g.theorem_gamma is None and g.lmi_gamma is not None


def test_library_names_its_own_argument(tmp_path):
    # The library's error names out_dir (the CLI renames it --out), and nothing is written.
    from mimopi._report._reproduce import reproduce as run

    target = tmp_path / "file"
    target.write_text("x")
    with pytest.raises(ValueError, match=r"^out_dir: .* exists and is not a directory$"):
        run(str(target), quick=True, progress=False)
    assert target.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_tuned_gains_table_is_the_plant_scope_certificate(quick_run):
    from mimopi._report.fig6_tuned_gains import plant_region

    rows = {r["label"]: r for r in csv.DictReader((quick_run / "tuned_gains.csv").open())}
    k_star = mimopi.certify(uav_guidance(), K_STAR, plant_region(), level="lmi", scope="plant")
    assert float(rows["K* (eq. K2)"]["gamma_lmi_plant"]) == pytest.approx(k_star.gamma, rel=1e-9)
    assert float(rows["K* (eq. K2)"]["energy_from_rest_plant"]) == pytest.approx(k_star.validity.max_energy, rel=1e-9)
    front = json.loads((quick_run / "fig6_plant_front.json").read_text())["rows"]
    plant_tuned = [r for r in front if r["label"].startswith("plant:")]
    assert plant_tuned and all(r["certified"] and r["energy"] > k_star.validity.max_energy for r in plant_tuned)
    assert "problem it solves" in (quick_run / "report.md").read_text()
