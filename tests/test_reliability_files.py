"""Files, memory, locks and signals (issue: reliability and security, items 3, 4, 13, 14)."""

import json
import os
import signal
import stat
import subprocess
import sys
import time

import pytest
from _cli import assert_usage_error, run

import mimopi as mp
from mimopi._io import atomic_write_text, read_json
from mimopi._report._output import OutputDir

ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False


# ---------------------------------------------------------------- item 3: --out and what it points to


@pytest.mark.skipif(not ROOT, reason="creating a device node needs root")
def test_out_writes_through_a_character_device_and_keeps_it(tmp_path, capsys):
    # Before: the node (same numbers as /dev/null) was deleted and replaced by a regular JSON file.
    dev = tmp_path / "null"
    os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    link = tmp_path / "to-null"
    link.symlink_to(dev)
    for target in (dev, link):
        code, out, err = run(capsys, "certify", "--out", str(target))
        assert code == 0, err
    assert stat.S_ISCHR(os.lstat(dev).st_mode) and os.path.islink(link)
    full = tmp_path / "full"
    os.mknod(full, 0o666 | stat.S_IFCHR, os.makedev(1, 7))  # /dev/full: every write fails
    code, out, err = run(capsys, "certify", "--out", str(full))
    assert_usage_error(code, err, "--out:")
    assert stat.S_ISCHR(os.lstat(full).st_mode)


def test_out_follows_a_symlink_and_keeps_the_files_mode(tmp_path, capsys):
    target = tmp_path / "cert.json"
    target.write_text("{}")
    os.chmod(target, 0o640)
    link = tmp_path / "latest.json"
    link.symlink_to(target)
    code, out, err = run(capsys, "certify", "--out", str(link))
    assert code == 0, err
    assert os.path.islink(link) and os.readlink(link) == str(target)
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o640
    assert json.loads(target.read_text())["feasible"] is True
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_out_refuses_a_fifo_and_dash_is_stdout(tmp_path, capsys):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    code, out, err = run(capsys, "certify", "--out", str(fifo))
    assert_usage_error(code, err, "--out: ")
    assert "not a regular file" in err and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    code, out, err = run(capsys, "certify", "--out", "-")
    assert code == 0, err
    assert json.loads(out)["feasible"] is True and "certified" in err  # the data on stdout, the summary on stderr


# ---------------------------------------------------------------- item 4: sizes checked before anything is allocated


def test_simulate_refuses_an_output_that_would_not_fit_in_memory():
    # Before: 4e8 output samples grew to ~23.5 GB and the kernel's OOM killer ended the process.
    t = time.perf_counter()
    with pytest.raises(mp.InputError, match=r"^dt: 4e\+08 output times would need about"):
        mp.simulate(mp.examples.uav_guidance(), mp.examples.K_STAR, [0.1, 0.1], 40.0, dt=1e-7)
    assert time.perf_counter() - t < 5


def test_gains_from_a_device_or_fifo_or_huge_file_are_refused(tmp_path, capsys):
    # Before: --gains /dev/zero grew without bound; a FIFO hung forever.
    code, out, err = run(capsys, "certify", "--gains", "/dev/zero")
    assert_usage_error(code, err, "--gains: /dev/zero is not a regular file")
    fifo = tmp_path / "gains.fifo"
    os.mkfifo(fifo)
    code, out, err = run(capsys, "certify", "--gains", str(fifo))
    assert_usage_error(code, err, "--gains:")
    big = tmp_path / "big.json"
    with open(big, "wb") as fh:
        fh.truncate(100 * 2**20)  # sparse: nothing is written
    code, out, err = run(capsys, "certify", "--gains", str(big))
    assert_usage_error(code, err, "--gains:")
    assert "bytes" in err


# ---------------------------------------------------------------- item 13: the report folder, locked and written as a set


def test_a_second_run_into_a_locked_report_folder_is_refused(tmp_path, capsys):
    # Before: two runs into one folder both exited 0 and left figures from one, run.json from the other.
    out = tmp_path / "report"
    with OutputDir(str(out)):
        code, _, err = run(capsys, "reproduce", "--out", str(out), "--quick", "--quiet")
    assert_usage_error(code, err, "--out: another mimopi run is writing into")


def test_report_is_swapped_in_as_a_set_and_an_interrupted_run_leaves_the_old_one(tmp_path):
    out = tmp_path / "report"
    with OutputDir(str(out)) as d:
        d.text("report.html", "old report")
        d.text("fig1.png", "old figure")
    (out / "notes.txt").write_text("the user's own file")
    with pytest.raises(KeyboardInterrupt), OutputDir(str(out)) as d:
        d.text("fig1.png", "new figure")
        raise KeyboardInterrupt  # before report.html of the new set is written
    assert (out / "fig1.png").read_text() == "old figure" and (out / "report.html").read_text() == "old report"
    with OutputDir(str(out)) as d:
        d.text("fig1.png", "new figure")
        d.text("report.html", "new report")
    assert (out / "fig1.png").read_text() == "new figure" and (out / "report.html").read_text() == "new report"
    assert (out / "notes.txt").read_text() == "the user's own file"
    assert not [p for p in os.listdir(tmp_path) if "mimopi-build" in p or "mimopi-old" in p]


def test_interrupted_reproduce_keeps_the_finished_report(tmp_path, monkeypatch):
    from mimopi._report import _reproduce

    out = tmp_path / "report"
    with OutputDir(str(out)) as d:
        d.text("report.html", "finished report")
        d.text("table3.csv", "old table")

    class NewTable:
        rows = ()

        @staticmethod
        def compute(plant):
            return NewTable()

        def write(self, out):
            out.text("table3.csv", "new table")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(_reproduce, "Table3", NewTable)
    monkeypatch.setattr(_reproduce.GammaMaps, "compute", interrupted)  # after the new Table 3 is written
    with pytest.raises(KeyboardInterrupt):
        mp.reproduce(str(out), quick=True, progress=False)
    assert sorted(os.listdir(out)) == ["report.html", "table3.csv"]
    assert (out / "table3.csv").read_text() == "old table"


# ---------------------------------------------------------------- item 14: SIGTERM and SIGINT, one rule


def test_sigterm_during_an_atomic_write_removes_the_temporary_file(tmp_path, capsys, monkeypatch):
    # Before: SIGTERM left a 20 MB .mimopi-*.tmp beside the output (SIGINT cleaned up).
    real_fsync = os.fsync

    def fsync_then_sigterm(fd):
        real_fsync(fd)
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(os, "fsync", fsync_then_sigterm)
    code, out, err = run(capsys, "certify", "--out", str(tmp_path / "cert.json"))
    assert code == 128 + signal.SIGTERM and err.strip() == "mimopi: interrupted", err
    assert os.listdir(tmp_path) == []
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL or callable(signal.getsignal(signal.SIGTERM))


def test_tune_interrupted_exits_130_like_every_command(tmp_path, capsys, monkeypatch):
    # Before: tune exited 0 after Ctrl-C while reproduce exited 130.
    from mimopi._tuning import nelder_mead

    def interrupted(self, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(nelder_mead.NelderMead, "refine", interrupted)
    code, out, err = run(
        capsys, "tune", "--seed", "0", "--maxiter", "2", "--popsize", "4", "--out", str(tmp_path / "K.json")
    )
    assert code == 130, err
    assert "interrupted" in err and json.loads((tmp_path / "K.json").read_text())["interrupted"] is True


def test_ctrl_c_during_start_up_is_one_line_and_exit_130():
    # Before: a Ctrl-C in the first second (while numpy and scipy import) printed a traceback.
    code = "import _mimopi_entry, sys; sys.argv = ['mimopi', '--version']; sys.exit(_mimopi_entry.main())"
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.15)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    if proc.returncode == 0:  # finished before the signal came: nothing to check on this machine
        pytest.skip("the start-up was faster than the signal")
    assert proc.returncode == 130 and "Traceback" not in err and err.strip() == "mimopi: interrupted", err


def test_read_json_names_its_argument_for_numbers_python_cannot_hold(tmp_path):
    p = tmp_path / "x.json"
    for text in ('{"g": 1' + "0" * 5000 + "}", '{"g": 1e400}', '{"g": NaN}'):
        p.write_text(text)
        with pytest.raises(mp.InputError, match="^certificate: "):
            read_json(p, "certificate")
    atomic_write_text(p, "{}")
    assert read_json(p, "certificate") == {}
