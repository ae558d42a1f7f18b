"""RefinedPartition: the greedy per-axis partition search around a sound level (each candidate a complete certificate)."""

import json

import numpy as np
import pytest

import mimopi as mp
from mimopi.exceptions import InputError, InputTypeError


def arm_box(scale):
    hw = scale * np.array([0.1, 0.1, 0.2, 0.2])
    return mp.Box(-hw, hw, samples=5)


def test_arm_splits_the_shoulder_axis_and_equals_that_partition_certified_directly():
    # At twice the default box one cell gives 0.2573; halving q1 alone 0.2380, q2 0.2562, the rates 0.2548 and
    # 0.2572 (measured): the search keeps q1, and with max_vertices=2048 stops before the next step.
    arm = mp.examples.two_link_arm()
    K, box = arm.reference_gains.K, arm_box(2.0)
    c = mp.RefinedPartition(mp.LMILevel(), max_vertices=2048, progress=False).certify(arm, K, box)
    ref = c.details["refinement"]
    assert c.feasible and ref["partition"] == [2, 1, 1, 1]
    assert [r["partition"] for r in ref["tried"]] == [
        [1, 1, 1, 1],
        [2, 1, 1, 1],
        [1, 2, 1, 1],
        [1, 1, 2, 1],
        [1, 1, 1, 2],
    ]
    assert "max_vertices=2048" in ref["stopped"] and "chosen by refinement among 5 partitions" in c.reason
    one = ref["tried"][0]["gamma"]
    assert all(r["gamma"] <= one * (1 + 1e-7) for r in ref["tried"][1:])  # refinements never raise gamma
    assert c.gamma <= 0.95 * one
    direct = mp.LMILevel(partition=(2, 1, 1, 1)).certify(arm, K, box)
    assert direct.gamma == pytest.approx(c.gamma, rel=1e-9)
    np.testing.assert_allclose(direct.P, c.P, rtol=1e-8, atol=1e-12)
    assert c.details["polytope"]["n_cells"] == 2


def test_exact_polytope_stops_at_the_first_step():
    # The four-tank's declared parameters are exact: no split lowers gamma, the start is kept.
    tank = mp.examples.quadruple_tank()
    c = mp.certify(tank, None, None, level=mp.RefinedPartition(progress=False))
    plain = mp.certify(tank, None, None, level="lmi")
    ref = c.details["refinement"]
    assert ref["partition"] == [1, 1, 1, 1] and len(ref["tried"]) == 5 and "min_gain" in ref["stopped"]
    assert c.gamma == pytest.approx(plain.gamma, rel=1e-9)


def test_options_are_validated():
    with pytest.raises(InputTypeError, match="level"):
        mp.RefinedPartition("lmi")
    with pytest.raises(InputError, match="min_gain"):
        mp.RefinedPartition(min_gain=1.5)
    with pytest.raises(InputError, match="max_vertices"):
        mp.RefinedPartition(max_vertices=0)
    with pytest.raises(InputError, match="max_seconds"):
        mp.RefinedPartition(max_seconds=-1)


def test_with_partition_copies_the_level():
    lv = mp.LMILevel(safety=3.0)
    two = lv.with_partition((2, 1))
    assert two.bound_options.partition == (2, 1) and two.bound_options.safety == 3.0
    assert lv.bound_options.partition == 1 and two.polytope is lv.polytope
    with pytest.raises(InputError, match="partition"):
        lv.with_partition(0)


def test_partition_auto_on_the_command_line(capsys):
    from _cli import run

    code, out, err = run(
        capsys, "certify", "--plant", "quadruple-tank", "--level", "lmi", "--partition", "auto", "--json"
    )
    assert code == 0, err
    d = json.loads(out)
    assert d["feasible"] and "chosen by refinement" in d["reason"]
    code, out, err = run(capsys, "certify", "--plant", "uav", "--convention", "paper-code", "--partition", "auto")
    assert code == 2 and "--partition" in err and "Traceback" not in err
