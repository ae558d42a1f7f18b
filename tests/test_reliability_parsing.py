"""Parsing found lax by attack (issue: reliability and security, items 15 and 16): plain decimals only,
certificate files that name ``--certificate`` whatever is wrong in them."""

import json

import numpy as np
import pytest
from _cli import assert_usage_error, run
from hypothesis import given, settings
from hypothesis import strategies as st

import mimopi as mp
from mimopi.cli._common import parse_intervals, parse_matrix, parse_vector

# ---------------------------------------------------------------- item 16: numbers are plain decimals


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--kp", "1_7,0.59;-0.59,1.96", "--ki", "3.49,0.18;-0.18,3.49"], "--kp:"),  # was read as 17
        (["--region", "-0_7:0_7,-0.3:0.3"], "--region:"),  # was +-7
        (["--kp", "١.7,0.59;-0.59,1.96", "--ki", "3.49,0.18;-0.18,3.49"], "--kp:"),  # Arabic-Indic digit
        (["--kp", "1.7,,0.59;-0.59,1.96", "--ki", "3.49,0.18;-0.18,3.49"], "--kp:"),  # an empty entry
        (["--samples", "4_0"], "--samples:"),
        (["--max-vertices", "1_0"], "--max-vertices"),
    ],
)
def test_cli_refuses_numbers_that_are_not_plain_decimals(capsys, argv, needle):
    code, out, err = run(capsys, "certify", *argv)
    assert_usage_error(code, err, needle)


def test_cli_simulate_and_falsify_options_are_plain_decimals(capsys):
    for argv in (["simulate", "--t-end", "1_0"], ["simulate", "--dt", "٠.1"], ["falsify", "--budget", "1_0"]):
        code, out, err = run(capsys, *argv)
        assert code == 2 and argv[1] in err and len(err.strip().splitlines()) == 1, err


def test_box_samples_must_be_integers():
    # Before: samples="55" became (5, 5) and samples=(2.9, 3) became (2, 3).
    for bad in ("55", (2.9, 3), 3.0, (True, 3)):
        with pytest.raises(mp.InputTypeError, match="^samples: "):
            mp.Box([-1.0, -1.0], [1.0, 1.0], samples=bad)
    assert mp.Box([-1.0, -1.0], [1.0, 1.0], samples=(np.int64(3), 5)).samples == (3, 5)


_ASCII_NUMBER = st.one_of(
    st.integers(-(10**6), 10**6).map(str),
    st.floats(allow_nan=False, allow_infinity=False, width=64).map(repr),
    st.floats(-1e3, 1e3).map(lambda x: f"{x:.5e}"),
)


@settings(max_examples=200, deadline=None)
@given(_ASCII_NUMBER)
def test_plain_decimals_read_exactly_as_float_reads_them(text):
    from mimopi.cli._common import number

    assert number(text) == float(text)


_PLAIN = r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("0123456789._-+eE ,;:١٢٣٠\u00a0")), min_size=1, max_size=12))
def test_number_grammar_fuzz(text):
    # Whatever the text: the grammar accepts exactly the ASCII decimal numbers, and a CLI parser either
    # refuses the text in one line naming its option or every number it read was a plain decimal.
    import re

    from mimopi.cli._common import number

    plain = re.fullmatch(_PLAIN, text) is not None
    try:
        value = number(text)
    except ValueError:
        assert not plain
    else:
        assert plain and value == float(text)
    tokens = [t for t in re.split(r"[,;:\s]+", text.strip().strip("[]")) if t]
    for parse in (parse_vector, parse_matrix, parse_intervals):
        try:
            parse(text, "--x")
        except ValueError as exc:
            assert str(exc).startswith("--x:") and "\n" not in str(exc)
        else:
            assert tokens and all(re.fullmatch(_PLAIN, t) for t in tokens), text
            assert ",," not in text.replace(" ", "")


def test_integer_grammar():
    from mimopi.cli._common import integer

    assert integer("40") == 40 and integer("-3") == -3
    for bad in ("1_0", "٤", " 4", "4.0", "0x10", ""):
        with pytest.raises(ValueError):
            integer(bad)


# ---------------------------------------------------------------- item 15: certificate files, every defect named


@pytest.fixture(scope="module")
def uav_cert():
    return mp.certify(mp.examples.uav_guidance(), mp.examples.K_STAR, mp.examples.REGIONS["Omega1"], level="lyapunov")


@pytest.mark.parametrize(
    "edit",
    [
        lambda t: t.replace('"gamma": ', '"gamma": 1' + "0" * 400 + " + 0 * "),  # a 400-digit gamma (OverflowError)
        lambda t: t.replace('"n_points": ', '"n_points": 1' + "0" * 5000 + " + 0 * "),  # a 5000-digit integer
        lambda t: t.replace('"u_ref": [', '"u_ref": ["a", '),
    ],
)
def test_malformed_certificate_files_name_the_option(tmp_path, capsys, uav_cert, edit):
    text = edit(uav_cert.to_json())
    text = text.replace(" + 0 * ", ', "_was": ')  # keep it JSON: the old value moves to a spare key
    path = tmp_path / "cert.json"
    path.write_text(text)
    code, out, err = run(capsys, "simulate", "--certificate", str(path), "--t-end", "1")
    assert_usage_error(code, err, "--certificate:")


def test_tampered_records_do_not_break_the_summary(uav_cert):
    d = uav_cert.to_dict()
    d["solver"] = {"solver": "X", "solve_time": "fast"}
    d["details"] = {"polytope": {"n_cells": "many", "absorbed": [1, 2]}, "bounds": {"entries": [3]}}
    text = mp.Certificate.from_dict(d).summary()
    assert "malformed" in text and "gamma" in text


def test_round_trip_keeps_the_state_and_input_names_in_the_validity_summary(uav_cert):
    back = mp.Certificate.from_dict(json.loads(uav_cert.to_json()))
    assert back.validity.summary_lines() == uav_cert.validity.summary_lines()
    assert back.validity.state_names == mp.examples.uav_guidance().state_names
