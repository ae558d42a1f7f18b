"""mimopi tune, and mimopi certify --gains reading its output."""

import json

import pytest
from _cli import assert_usage_error, run

import mimopi
from mimopi.examples import REGIONS, uav_guidance

FAST = ["--seed", "0", "--structure", "coupled", "--maxiter", "3", "--popsize", "5", "--no-progress"]


def test_tune_then_certify_reads_the_gains(capsys, tmp_path):
    path = tmp_path / "K.json"
    code, out, err = run(capsys, "tune", *FAST, "--out", str(path))
    assert code == 0, err
    assert "method" in out and "gamma" in out
    saved = json.loads(path.read_text())
    assert saved["method"] == "search" and saved["certified"]
    code, out, err = run(capsys, "certify", "--gains", str(path), "--json")
    assert code == 0, err
    cert = json.loads(out)
    assert cert["feasible"] and cert["gamma"] == saved["gamma"]
    assert cert["K"] == saved["K"]
    # The same gains through the API.
    gains = mimopi.PIGains.from_json(path)
    assert mimopi.certify(uav_guidance(), gains, REGIONS["Omega1"]).gamma == saved["gamma"]


def test_tune_json_is_deterministic(capsys):
    code, out1, _ = run(capsys, "tune", *FAST, "--json")
    code2, out2, _ = run(capsys, "tune", *FAST, "--json")
    assert code == code2 == 0
    a, b = json.loads(out1), json.loads(out2)
    assert a["K"] == b["K"] and a["gamma"] == b["gamma"]


def test_tune_lmi(capsys, tmp_path):
    path = tmp_path / "lmi.json"
    code, out, err = run(
        capsys, "tune", "--method", "lmi", "--region=-0.5:0.5,-0.22:0.22", "--json", "--out", str(path)
    )
    assert code == 0, err
    res = json.loads(out)
    assert res["method"] == "lmi" and res["synthesis"]["status"] == "optimal"
    assert res["synthesis"]["gamma_bound"] > 0 and res["rate_check"]["holds"]
    code, out, err = run(capsys, "certify", "--gains", str(path), "--level", "lyapunov", "--region=-0.5:0.5,-0.22:0.22")
    assert code == 0 and "certified" in out


def test_tune_plot(capsys, tmp_path):
    png = tmp_path / "conv.png"
    code, _, err = run(capsys, "tune", *FAST, "--plot", str(png))
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10000


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--method", "bayes"], "--method: must be one of"),
        (["--structure", "banded"], "--structure: must be one of"),
        (["--objective", "W"], "--objective: must be one of"),
        (["--strategy", "pso"], "--strategy: must be one of"),
        (["--level", "nope"], "--level: must be one of"),
        (["--maxiter", "0"], "--maxiter: must be >= 1"),
        (["--executor", "gpu"], "--executor:"),
        (["--bounds", "0:1,0:1"], "--bounds: expected (6, 2)"),
        (["--bounds", "0:1,x"], "--bounds: malformed interval"),
        (["--method", "lmi", "--structure", "coupled"], "--structure: not used by --method lmi"),
        (
            ["--method", "lmi", "--no-limits"],
            "--no-limits: the LMI synthesis needs the plant's rate limits or --gain-bound",
        ),
        (["--out", "/nonexistent/dir/K.json"], "--out: directory"),
        (["--region", "0.1:0.2,-1:1"], "--region: must contain the origin"),
        (["--gain-bound", "-1"], "--gain-bound: must be a finite number > 0"),
    ],
)
def test_bad_arguments_exit_2_one_line(capsys, argv, message):
    base = [] if "--structure" in argv or "--method" in argv else ["--structure", "coupled"]
    code, out, err = run(capsys, "tune", "--no-progress", *base, *argv)
    assert_usage_error(code, err, message)


def test_tune_takes_the_weights_of_certify(capsys, tmp_path):
    # the same --weight-s / --weight-w parser as mimopi certify: the tuned gamma is the weighted one
    path = tmp_path / "K.json"
    weights = ["--weight-s", "1.5,1.5", "--weight-w", "1,2"]
    code, out, err = run(capsys, "tune", *FAST, "--no-local", *weights, "--out", str(path))
    assert code == 0, err
    assert "weights  " in out and "W_z = diag(1.5, 1.5) on C e, W_w = diag(1, 2)" in out
    saved = json.loads(path.read_text())
    assert saved["certificate"]["weights"] == {"s": [[1.5, 0.0], [0.0, 1.5]], "w": [[1.0, 0.0], [0.0, 2.0]]}
    code, out, err = run(capsys, "certify", "--gains", str(path), *weights, "--json")
    assert code == 0, err
    assert json.loads(out)["gamma"] == saved["gamma"] and json.loads(out)["weights"] == saved["certificate"]["weights"]
    for argv, message in (
        (["--weight-s", "1,2,3"], "--weight-s: has shape (3, 3)"),
        (["--objective", "I", "--weight-w", "2,2"], "objective: 'I' takes no weights"),
    ):
        code, _, err = run(capsys, "tune", *FAST, *argv)
        assert_usage_error(code, err, message)
