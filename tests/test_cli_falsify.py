import json

import pytest
from _cli import assert_usage_error, run

from mimopi.cli import main

OMEGA4 = "--region=-0.1:0.1,-0.06:0.06"
SMALL = ("--budget", "8", "--t-end", "8")


def test_certifies_then_falsifies(capsys):
    code, out, err = run(capsys, "falsify", OMEGA4, "--level", "lmi", *SMALL)
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0].startswith("certified: gamma = 2.12463 (lmi")
    assert "runs           8 of budget 8: 8 valid, 0 excluded" in out
    assert "verdict        no violation found" in out
    ratio = float(next(x for x in lines if x.startswith("worst ratio")).split()[2])
    assert 0.5 < ratio < 1.0


def test_json_out_and_plot(capsys, tmp_path):
    out_file, fig = tmp_path / "res.json", tmp_path / "fig.png"
    code, out, _ = run(
        capsys,
        "falsify",
        OMEGA4,
        "--level",
        "lyapunov",
        *SMALL,
        "--seed",
        "3",
        "--json",
        "--out",
        str(out_file),
        "--plot",
        str(fig),
    )
    assert code == 0
    data = json.loads(out)
    assert data == json.loads(out_file.read_text())
    assert data["certified"] is True and data["certificate"]["level"] == "lyapunov"
    f = data["falsification"]
    assert f["seed"] == 3 and f["budget"] == 8 and f["n_evaluated"] == 8 and f["violated"] is False
    assert 0.0 < f["worst_ratio"] < 1.0 and f["model"] == "frozen"
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and fig.stat().st_size > 20000


def test_gamma_scale_breaks_it_and_strict_exits_1(capsys):
    code, out, _ = run(capsys, "falsify", OMEGA4, "--level", "lmi", *SMALL, "--gamma-scale", "0.5", "--strict")
    assert code == 1
    assert "testing gamma x 0.5 = 1.06232 (NOT a certified value)" in out
    assert "verdict        VIOLATED" in out
    code, _, _ = run(capsys, "falsify", OMEGA4, "--level", "lmi", *SMALL, "--gamma-scale", "0.5")
    assert code == 0  # without --strict a violation is an answer, not an error


def test_not_certified_has_nothing_to_falsify(capsys):
    args = ("falsify", "--level", "paper", "--u-box", "limits", "--budget", "3")
    code, out, err = run(capsys, *args)
    assert code == 0 and err == ""
    assert out.startswith("not certified: nothing to falsify (") and len(out.strip().splitlines()) == 1
    code, _, _ = run(capsys, *args, "--strict")
    assert code == 1
    code, out, _ = run(capsys, *args, "--json")
    data = json.loads(out)
    assert data["certified"] is False and data["falsification"] is None
    assert data["message"].startswith("not certified: nothing to falsify")


@pytest.mark.parametrize(
    "argv, message",
    [
        (("--budget", "0"), "--budget: must be >= 1"),
        (("--level", "exact"), "--level: must be one of"),
        (("--model", "exact"), "--model: must be one of"),
        (("--limits", "magnitude"), "--limits: must be one of 'plant', 'none'"),
        (("--gamma-scale", "-1"), "--gamma-scale: must be a finite number > 0"),
        (("--max-level", "0"), "--max-level: must be a finite number > 0"),
        (("--t-end", "0"), "--t-end: must be a finite number > 0"),
        (("--t-end", "inf"), "--t-end: must be a finite number > 0"),
        (("--gamma-scale", "inf"), "--gamma-scale: must be a finite number > 0"),
        (("--out", "/nonexistent/dir/x.json"), "--out: directory"),
        (("--plot", "/nonexistent/dir/x.png"), "--plot: directory"),
        (("--kp", "1,2"), "--ki: give both --kp and --ki"),
        (("--region", "-1:1"), "--region: has 1 intervals"),
        (("--budget", "two"), "argument --budget: invalid integer value"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, argv, message):
    code, out, err = run(capsys, "falsify", *argv)
    assert_usage_error(code, err, message)
    assert out == ""


def test_falsify_is_listed(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["falsify", "--help"])
    out, _ = capsys.readouterr()
    assert exc.value.code == 0 and "--gamma-scale" in out and "--budget" in out
