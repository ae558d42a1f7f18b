"""Property: no argument string from a grammar of plausible mistakes makes the CLI print a traceback."""

import contextlib
import io
import tempfile

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mimopi.cli import main

numbers = st.sampled_from(["1", "-2.5", "0", "nan", "inf", "-inf", "1e400", "x", "", "1.2.3", "3e-2", "+4"])


@st.composite
def matrix(draw):
    rows = draw(st.integers(0, 3))
    cols = draw(st.integers(0, 3))
    body = ";".join(",".join(draw(numbers) for _ in range(cols)) for _ in range(rows))
    return draw(st.sampled_from([body, f"[{body}]", body.replace(",", " "), body + ";", ";" + body, body.replace(";", ",")]))


@st.composite
def region(draw):
    parts = []
    for _ in range(draw(st.integers(0, 3))):
        a, b = draw(numbers), draw(numbers)
        parts.append(draw(st.sampled_from([f"{a}:{b}", f"{a}-{b}", f"{a}", f"{a}:{b}:{a}", f"{b}:{a}"])))
    return ",".join(parts)


option = st.one_of(
    st.tuples(st.just("--kp"), matrix()),
    st.tuples(st.just("--ki"), matrix()),
    st.tuples(st.just("--region"), region()),
    st.tuples(st.just("--samples"), st.sampled_from(["0", "1", "-3", "a", "1.5", "40,20", "3,3,3", ""])),
    st.tuples(st.just("--plant"), st.sampled_from(["uav", "attitude", "", "boeing", "x.py:f", ":", "uav:", "/tmp:make",
                                                    "nofile.py:", "a.py:not-an-identifier"])),
    st.tuples(st.just("--level"), st.sampled_from(["paper", "lyapunov", "PAPER", "", "lmi2"])),
    st.tuples(st.just("--convention"), st.sampled_from(["theorem", "paper-code", "paper_code", ""])),
    st.tuples(st.just("--axes"), st.sampled_from(["0,0", "-1:1:5,0", "1:-1:5,0", "a,b", "0", "-1:1:1,-1:1:3"])),
    st.tuples(st.just("--gains"), st.sampled_from(["/nonexistent.json", "/etc/hostname", "/"])),
    st.tuples(st.just("--out"), st.sampled_from(["{tmp}/missing-dir/x", "{tmp}/x.json", "{tmp}"])),
    st.tuples(st.sampled_from(["--json", "--strict", "--bogus", "-k", "--kp"]), st.just(None)),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["certify", "field", "reproduce", "nonsense", ""]), st.lists(option, max_size=4))
def test_cli_never_prints_a_traceback(command, options):
    with tempfile.TemporaryDirectory() as tmp:
        blocker = f"{tmp}/a-file"
        open(blocker, "w").close()
        argv = [command] if command else []
        for opt, value in options:
            if command == "reproduce":
                continue  # a valid reproduce run takes a while; only its failure path is fuzzed here
            argv.append(opt)
            if value is not None:
                argv.append(value.replace("{tmp}", tmp))
        if command == "reproduce":
            argv += ["--quick", "--out", f"{blocker}/out"]  # cannot be created: its parent is a file
        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = main(argv)
        text = err.getvalue()
        assert code in (0, 1, 2), (argv, code, text)
        assert "Traceback" not in text, (argv, text)
        if code == 2:
            assert len(text.strip().splitlines()) <= 1 or not command, (argv, text)
