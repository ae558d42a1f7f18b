"""Reliability of the command line: every option of every subcommand rejects bad values with one line.

Table-driven: each row is a command line and the option its one-line error must
name. The command exits 2, prints nothing but that line on stderr (no
traceback), and writes no output file.
"""

import contextlib
import io
import json
import os

import numpy as np
import pytest
from _plant_files import PLANT_FILE

import mimopi as mp
from mimopi.cli import build_parser, main

BROKEN_IMPORT = "import numpy as np\nraise ImportError('no module named foo')\n"
EXIT_IMPORT = "import sys\nsys.exit(0)\n"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    (d / "plants.py").write_text(PLANT_FILE)
    (d / "broken_import.py").write_text(BROKEN_IMPORT)
    (d / "exit_import.py").write_text(EXIT_IMPORT)
    (d / "bad.json").write_text("{not json")
    (d / "list.json").write_text("[1, 2]")
    (d / "binary.json").write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    (d / "gains_wrong.json").write_text(json.dumps({"KP": [[1.0]], "KI": [[1.0]]}))
    (d / "cert_bad.json").write_text(json.dumps({"feasible": "yes"}))
    (d / "a-file").write_text("")
    return d


def run(argv):
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


# (argv, the option the error must name); "{d}" is the fixture directory.
CASES = [
    # --- every command: plants, gains, outputs
    (["certify", "--plant", "boeing"], "--plant"),
    (["certify", "--plant", "{d}/missing.py:make"], "--plant"),
    (["certify", "--plant", "{d}/plants.py:nope"], "--plant"),
    (["certify", "--plant", "{d}/plants.py:not-an-id"], "--plant"),
    (["certify", "--plant", "{d}/plants.py:not_a_plant"], "--plant"),
    (["certify", "--plant", "{d}/plants.py:broken"], "--plant"),
    (["certify", "--plant", "{d}/plants.py:exits"], "--plant"),
    (["certify", "--plant", "{d}/broken_import.py:make"], "--plant"),
    (["certify", "--plant", "{d}/exit_import.py:make"], "--plant"),
    (["certify", "--plant", "{d}:make"], "--plant"),
    (["certify", "--kp", "1,2;3,4"], "--ki"),
    (["certify", "--kp", "1,2;3", "--ki", "1,0;0,1"], "--kp"),
    (["certify", "--kp", "1,2,3;4,5,6", "--ki", "1,0;0,1"], "--kp"),
    (["certify", "--kp", "1,nan;0,1", "--ki", "1,0;0,1"], "--kp"),
    (["certify", "--kp", "1,1e400;0,1", "--ki", "1,0;0,1"], "--kp"),
    (["certify", "--kp", "1,x;0,1", "--ki", "1,0;0,1"], "--kp"),
    (["certify", "--kp", "1,0;0,1", "--ki", "1,0"], "--ki"),
    (["certify", "--gains", "{d}/missing.json"], "--gains"),
    (["certify", "--gains", "{d}/bad.json"], "--gains"),
    (["certify", "--gains", "{d}/list.json"], "--gains"),
    (["certify", "--gains", "{d}/binary.json"], "--gains"),
    (["certify", "--gains", "{d}"], "--gains"),
    (["certify", "--gains", "{d}/gains_wrong.json"], "--gains"),
    (["certify", "--gains", "{d}/gains_wrong.json", "--kp", "1,0;0,1"], "--gains"),
    (["certify", "--out", "{d}/no-such-dir/x.json"], "--out"),
    (["certify", "--out", "{d}"], "--out"),
    (["certify", "--out", "{d}/a-file/x.json"], "--out"),
    # --- certify
    (["certify", "--weight-s", "1,2,3"], "--weight-s"),
    (["certify", "--weight-s", "1,x"], "--weight-s"),
    (["certify", "--weight-w", "1,-2"], "--weight-w"),
    (["certify", "--weight-w", "1,2;2,1"], "--weight-w"),
    (["certify", "--weight-w", "1,2;0,1"], "--weight-w"),
    (["tune", "--weight-s", "1,2,3"], "--weight-s"),
    (["tune", "--weight-w", "1,-2"], "--weight-w"),
    (
        [
            "certify",
            "--u-box=-0.2618:0.2618,0.8:1.2",
            "--w-box=-0.02:0.02,-0.02:0.02",
            "--scope",
            "plant",
            "--bounds",
            "grid",
        ],
        "--bounds",
    ),
    (["certify", "--region", "-1:1"], "--region"),
    (["certify", "--region", "1:-1,-1:1"], "--region"),
    (["certify", "--region", "0.1:1,-1:1"], "--region"),
    (["certify", "--region", "-1:1,-inf:1"], "--region"),
    (["certify", "--region", "-1:1:2,-1:1"], "--region"),
    (["certify", "--region", "a:b,-1:1"], "--region"),
    (["certify", "--region", ""], "--region"),
    (["certify", "--samples", "1"], "--samples"),
    (["certify", "--samples", "a"], "--samples"),
    (["certify", "--samples", "3,3,3"], "--samples"),
    (["certify", "--samples", "100000,100000"], "--samples"),
    (["certify", "--level", "best"], "--level"),
    (["certify", "--convention", "paper_code"], "--convention"),
    (["certify", "--level", "lmi", "--convention", "paper-code"], "--convention"),
    (["certify", "--convention", "paper-code", "--u-box", "limits"], "--convention"),
    (["certify", "--u-box", "-1:1"], "--u-box"),
    (["certify", "--u-box", "1:-1,0:1"], "--u-box"),
    (["certify", "--u-box", "lims"], "--u-box"),
    (["certify", "--plant", "{d}/plants.py:make", "--u-box", "limits"], "--u-box"),
    (["certify", "--w-box", "0.02:-0.02,-0.02:0.02", "--u-box", "limits"], "--w-box"),
    (["certify", "--w-box", "-0.02:0.02"], "--w-box"),
    (["certify", "--scope", "all"], "--scope"),
    (["certify", "--scope", "plant"], "--scope"),
    (["certify", "--bounds", "exact"], "--bounds"),
    (["certify", "--partition", "0"], "--partition"),
    (["certify", "--partition", "x"], "--partition"),
    (["certify", "--partition", "1,2,3"], "partition"),
    (["certify", "--max-vertices", "0"], "--max-vertices"),
    (["certify", "--max-vertices", "x"], "--max-vertices"),
    (["certify", "--solver", "CLARABEL"], "--solver"),
    (["certify", "--level", "lmi", "--solver", "GUROBI_NOT_HERE"], "--solver"),
    (["certify", "--bogus"], "unrecognized"),
    # --- field
    (["field", "--axes", "0"], "--axes"),
    (["field", "--axes", "1:-1:5,0"], "--axes"),
    (["field", "--axes", "-1:1:1,0"], "--axes"),
    (["field", "--axes", "-1:1:x,0"], "--axes"),
    (["field", "--axes", "nan,0"], "--axes"),
    (["field", "--axes", "0,0", "--plot", "{d}/f.png"], "--axes"),
    (["field", "--axes", "-1:1:5,inf"], "--axes"),
    (["field", "--axes", "-1:1:100000000,-1:1:100000000"], "--axes"),
    (["field", "--convention", "x"], "--convention"),
    (["field", "--width-axis", "5"], "--width-axis"),
    (["field", "--width-axis", "-1"], "--width-axis"),
    (["field", "--width-axis", "x"], "--width-axis"),
    (["field", "--out", "{d}/no-such-dir/f.csv"], "--out"),
    (["field", "--plot", "{d}/no-such-dir/f.png"], "--plot"),
    (["field", "--plot", "{d}/f.unknownformat"], "--plot"),
    # --- simulate
    (["simulate", "--t-end", "0"], "--t-end"),
    (["simulate", "--t-end", "-1"], "--t-end"),
    (["simulate", "--t-end", "nan"], "--t-end"),
    (["simulate", "--t-end", "inf"], "--t-end"),
    (["simulate", "--t-end", "x"], "--t-end"),
    (["simulate", "--e0", "1"], "--e0"),
    (["simulate", "--e0", "1,2,3"], "--e0"),
    (["simulate", "--e0", "1,nan"], "--e0"),
    (["simulate", "--e0", "a,b"], "--e0"),
    (["simulate", "--plant", "{d}/plants.py:make"], "--e0"),
    (["simulate", "--preset", "fast"], "--preset"),
    (["simulate", "--limits", "rate"], "--limits"),
    (["simulate", "--limits", "plant", "--no-limits"], "--no-limits"),
    (["simulate", "--anti-windup", "clamping"], "--anti-windup"),
    (["simulate", "--tracking-time", "0"], "--tracking-time"),
    (["simulate", "--tracking-time", "nan"], "--tracking-time"),
    (["simulate", "--u-int0", "1"], "--u-int0"),
    (["simulate", "--u-int0", "x,y"], "--u-int0"),
    (["simulate", "--u0", "0,1", "--limits", "magnitude"], "--u0"),
    (["simulate", "--u0", "5,5"], "--u0"),
    (["simulate", "--u0", "1"], "--u0"),
    (["simulate", "--disturbance", "sine:1:2"], "--disturbance"),
    (["simulate", "--disturbance", "sin:1"], "--disturbance"),
    (["simulate", "--disturbance", "sin:a:1"], "--disturbance"),
    (["simulate", "--disturbance", "sin:1,2,3:1"], "--disturbance"),
    (["simulate", "--disturbance", "sin:nan:1"], "--disturbance"),
    (["simulate", "--disturbance", "step:1:-2"], "--disturbance"),
    (["simulate", "--disturbance", "step:1:1,2"], "--disturbance"),
    (["simulate", "--disturbance", "pulse:1:0:0"], "--disturbance"),
    (["simulate", "--disturbance", "pulse:1:0"], "--disturbance"),
    (["simulate", "--disturbance", "noise:1:0"], "--disturbance"),
    (["simulate", "--disturbance", "noise:-1:1"], "--disturbance"),
    (["simulate", "--disturbance", "noise:1:1:1.5"], "--disturbance"),
    (["simulate", "--disturbance", "noise:1:1:-3"], "--disturbance"),
    (["simulate", "--method", "Euler"], "--method"),
    (["simulate", "--rtol", "0"], "--rtol"),
    (["simulate", "--atol", "-1"], "--atol"),
    (["simulate", "--dt", "0"], "--dt"),
    (["simulate", "--dt", "inf"], "--dt"),
    (["simulate", "--step", "-0.1", "--method", "RK4"], "--step"),
    (["simulate", "--certificate", "{d}/missing.json"], "--certificate"),
    (["simulate", "--certificate", "{d}/bad.json"], "--certificate"),
    (["simulate", "--certificate", "{d}/cert_bad.json"], "--certificate"),
    (["simulate", "--certificate", "{d}/binary.json"], "--certificate"),
    (["simulate", "--plot-kind", "bode"], "--plot-kind"),
    (
        [
            "simulate",
            "--plant",
            "{d}/plants.py:make",
            "--e0",
            "1",
            "--plot",
            "{d}/p.png",
            "--plot-kind",
            "phase",
            "--t-end",
            "0.1",
        ],
        "--plot-kind",
    ),
    (["simulate", "--out", "{d}/no-such-dir/t.csv"], "--out"),
    (["simulate", "--plot", "{d}/a-file/p.png"], "--plot"),
    # --- tune
    (["tune", "--method", "bayes"], "--method"),
    (["tune", "--level", "x"], "--level"),
    (["tune", "--convention", "x"], "--convention"),
    (["tune", "--objective", "speed"], "--objective"),
    (["tune", "--structure", "sparse"], "--structure"),
    (["tune", "--strategy", "random"], "--strategy"),
    (["tune", "--bounds", "0:1"], "--bounds"),
    (["tune", "--bounds", "1:0,0:1,0:1,0:1,0:1,0:1,0:1,0:1"], "--bounds"),
    (["tune", "--bounds", "a:b"], "--bounds"),
    (["tune", "--seed", "-1"], "--seed"),
    (["tune", "--seed", "1.5"], "--seed"),
    (["tune", "--maxiter", "0"], "--maxiter"),
    (["tune", "--popsize", "0"], "--popsize"),
    (["tune", "--grid-points", "1", "--strategy", "grid"], "--grid-points"),
    (["tune", "--workers", "0"], "--workers"),
    (["tune", "--gain-bound", "0"], "--gain-bound"),
    (["tune", "--gain-bound", "nan"], "--gain-bound"),
    (["tune", "--method", "iterated-lmi", "--start", "K*"], "--start"),
    (["tune", "--max-steps", "0"], "--max-steps"),
    (["tune", "--max-seconds", "-1"], "--max-seconds"),
    (["tune", "--max-seconds", "inf"], "--max-seconds"),
    (["tune", "--executor", "threads"], "--executor"),
    (["tune", "--method", "lmi", "--structure", "diagonal"], "--structure"),
    (["tune", "--method", "lmi", "--bounds", "0:1"], "--bounds"),
    (["tune", "--method", "lmi", "--objective", "R"], "--objective"),
    (["tune", "--region", "-1:1"], "--region"),
    (["tune", "--samples", "0"], "--samples"),
    (["tune", "--out", "{d}/no-such-dir/t.json"], "--out"),
    (["tune", "--plot", "{d}"], "--plot"),
    # tune for the plant (issue 15 part 3)
    (["tune", "--scope", "plant"], "--scope"),
    (["tune", "--scope", "everything"], "--scope"),
    (["tune", "--scope", "plant", "--w-box", "-0.02:0.02,-0.02:0.02"], "--scope"),
    (["tune", "--scope", "plant", "--w-box", "-0.02:0.02,-0.02:0.02", "--u-box", "-0.26:0.26,0.8:1.2"], "--gamma-max"),
    (["tune", "--objective", "plant-gamma", "--w-box", "-0.02:0.02,-0.02:0.02", "--u-box", "limits"], "--budget"),
    (["tune", "--objective", "budget", "--gamma-max", "0", "--w-box", "-1:1,-1:1", "--u-box", "limits"], "--gamma-max"),
    (
        ["tune", "--objective", "plant-gamma", "--budget", "nan", "--w-box", "-1:1,-1:1", "--u-box", "limits"],
        "--budget",
    ),
    (["tune", "--scope", "plant", "--objective", "R", "--w-box", "-1:1,-1:1", "--u-box", "limits"], "--objective"),
    (["tune", "--scope", "plant", "--w-box", "1:-1,-1:1", "--u-box", "limits", "--gamma-max", "3"], "--w-box"),
    (["tune", "--scope", "plant", "--w-box", "-1:1", "--u-box", "limits", "--gamma-max", "3"], "--w-box"),
    (["tune", "--scope", "plant", "--w-box", "a:b,-1:1", "--u-box", "limits", "--gamma-max", "3"], "--w-box"),
    (["tune", "--w-box", "-1:1,-1:1"], "--w-box"),
    (["tune", "--gamma-max", "3"], "--gamma-max"),
    (["tune", "--budget", "1e-4", "--objective", "budget"], "--budget"),
    (
        [
            "tune",
            "--scope",
            "plant",
            "--convention",
            "paper-code",
            "--w-box",
            "-1:1,-1:1",
            "--u-box",
            "limits",
            "--gamma-max",
            "3",
        ],
        "--scope",
    ),  # fmt: skip
    (
        [
            "tune",
            "--method",
            "lmi",
            "--scope",
            "plant",
            "--w-box",
            "-1:1,-1:1",
            "--u-box",
            "limits",
            "--gamma-max",
            "3",
        ],
        "--objective",
    ),  # fmt: skip
    # --- falsify
    (["falsify", "--region", "-1:1"], "--region"),
    (["falsify", "--samples", "1"], "--samples"),
    (["falsify", "--level", "best"], "--level"),
    (["falsify", "--convention", "x"], "--convention"),
    (["falsify", "--convention", "paper-code", "--u-box", "limits"], "--convention"),
    (["falsify", "--level", "lmi", "--convention", "paper-code"], "--convention"),
    (["falsify", "--u-box", "1:-1,0:1"], "--u-box"),
    (["falsify", "--w-box", "0.02:-0.02,-0.02:0.02", "--u-box", "limits"], "--w-box"),
    (["falsify", "--scope", "plant"], "--scope"),
    (["falsify", "--partition", "0"], "--partition"),
    (["falsify", "--budget", "0"], "--budget"),
    (["falsify", "--budget", "1.5"], "--budget"),
    (["falsify", "--seed", "x"], "--seed"),
    (["falsify", "--t-end", "inf"], "--t-end"),
    (["falsify", "--max-level", "0"], "--max-level"),
    (["falsify", "--model", "linear"], "--model"),
    (["falsify", "--limits", "rate"], "--limits"),
    (["falsify", "--gamma-scale", "nan"], "--gamma-scale"),
    (["falsify", "--kp", "1,2;3,4"], "--ki"),
    (["falsify", "--kp", "1,0;0,1", "--ki", "1,0"], "--ki"),
    (["falsify", "--gains", "{d}/bad.json"], "--gains"),
    (["falsify", "--plant", "{d}/plants.py:not_a_plant"], "--plant"),
    (["falsify", "--out", "{d}/no-such-dir/x.json"], "--out"),
    (["falsify", "--plot", "{d}/x.unknownformat"], "--plot"),
    # --- reproduce
    (["reproduce", "--out", "{d}/a-file"], "--out"),
    (["reproduce", "--out", "{d}/a-file/sub"], "--out"),
    (["reproduce", "--quick", "--bogus"], "unrecognized"),
    # --- no command, unknown command
    (["nonsense"], "invalid choice"),
]


@pytest.mark.parametrize("argv,option", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_option_is_one_line_naming_it(files, argv, option):
    argv = [a.replace("{d}", str(files)) for a in argv]
    before = set(os.listdir(files))
    code, out, err = run(argv)
    assert code == 2, (argv, code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, (argv, err)
    assert "Traceback" not in err
    assert option in lines[0], (argv, lines[0])
    assert not lines[0].startswith("mimopi: internal error"), lines[0]
    assert set(os.listdir(files)) <= before | {"__pycache__"}, "a failed command wrote a file"


def test_every_option_of_every_command_is_in_the_table():
    """Each subcommand's options (except flags without a value and --help) appear in some row above."""
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    covered = {(argv[0], tok) for argv, _ in CASES for tok in argv if tok.startswith("--")}
    missing = []
    flags_ok = {"--json", "--strict", "--quick", "--quiet", "--no-local", "--no-limits", "--no-progress", "--help"}
    for name, p in sub.choices.items():
        for action in p._actions:
            for opt in action.option_strings:
                if opt.startswith("--") and opt not in flags_ok and (name, opt) not in covered:
                    missing.append(f"{name} {opt}")
    # --label is free text, --kp/--ki/--gains are shared and covered under certify
    allowed = {
        "simulate --label",
        "field --kp",
        "field --ki",
        "field --gains",
        "simulate --kp",
        "simulate --ki",
        "simulate --gains",
        "tune --plant",
        "field --plant",
        "simulate --plant",
    }
    assert set(missing) <= allowed, sorted(set(missing) - allowed)


def test_user_plant_failing_mid_simulation_names_time_and_point_and_writes_nothing(files, tmp_path):
    out = tmp_path / "traj.csv"
    for factory, what in (("fails_midway", "raised ZeroDivisionError: boom"), ("nan_midway", "returned NaN or inf")):
        code, _, err = run(
            [
                "simulate",
                "--plant",
                f"{files}/plants.py:{factory}",
                "--e0",
                "1",
                "--t-end",
                "5",
                "--out",
                str(out),
                "--plot",
                str(tmp_path / "p.png"),
            ]
        )
        assert code == 2, err
        line = err.strip()
        assert len(line.splitlines()) == 1 and "Traceback" not in err
        name = "midway" if factory == "fails_midway" else "nanplant"
        assert line.startswith("mimopi: error: simulate: at t = ") and f"plant '{name}': f " in line, line
        assert what in line and "e=[0.6" in line and "u=[" in line, line
        assert not out.exists() and not (tmp_path / "p.png").exists()
        assert not [p for p in os.listdir(tmp_path) if p.startswith(".mimopi-")]


def test_integration_failure_is_exit_1_one_line(monkeypatch):
    import importlib

    sim = importlib.import_module("mimopi._simulation.solve_ivp")

    def boom(*args, **kwargs):
        raise mp.IntegrationError(
            "simulate: the RK45 integration failed near t = 1 s: Required step size is less than spacing"
        )

    monkeypatch.setattr(sim.SolveIVP, "integrate", boom)
    code, _, err = run(["simulate", "--t-end", "1"])
    assert code == 1 and err.strip().startswith("mimopi: error: simulate: the RK45 integration failed")
    assert len(err.strip().splitlines()) == 1


def test_a_bug_is_one_line_exit_3_unless_asked_for_the_traceback(monkeypatch):
    import importlib

    certify_module = importlib.import_module("mimopi.cli.certify")

    def bug(*args, **kwargs):
        raise KeyError("oops")

    monkeypatch.setattr(certify_module, "certify", bug)
    code, _, err = run(["certify"])
    assert code == 3 and "internal error" in err and len(err.strip().splitlines()) == 1
    monkeypatch.setenv("MIMOPI_TRACEBACK", "1")
    with pytest.raises(KeyError):
        main(["certify"])


def test_plant_file_help_says_it_runs_code():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("certify", "falsify", "field", "simulate", "tune"):
        text = sub.choices[name].format_help()
        assert "file.py:factory" in text and "runs" in text and "trust" in text, name


def test_output_written_atomically_on_success(files, tmp_path):
    path = tmp_path / "cert.json"
    code, _, _ = run(["certify", "--out", str(path)])
    assert code == 0
    data = json.loads(path.read_text())
    assert data["feasible"] is True and np.isfinite(data["gamma"])
    assert sorted(os.listdir(tmp_path)) == ["cert.json"]
