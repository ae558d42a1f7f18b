import json

import numpy as np
import pytest

import mimopi as mp
from mimopi.examples.uav import K0, K_STAR


def test_perturbed_subtracts_identity_blocks():
    K = K0.perturbed(0.5)
    np.testing.assert_allclose(K.KP, K0.KP - 0.5 * np.eye(2))
    np.testing.assert_allclose(K.KI, K0.KI - 0.5 * np.eye(2))
    assert K.K.shape == (2, 4)


def test_gains_are_read_only_and_validated():
    K = mp.PIGains([[1.0, 2.0]], [[3.0, 4.0]])
    with pytest.raises(ValueError):
        K.KP[0, 0] = 5.0
    with pytest.raises(ValueError, match="KP: contains NaN"):
        mp.PIGains([[np.nan]], [[1.0]])
    with pytest.raises(ValueError, match="KI: expected 1 rows"):
        mp.PIGains([[1.0]], [[1.0], [2.0]])
    with pytest.raises(TypeError, match="KP: expected numbers"):
        mp.PIGains("1,2", [[1.0]])


def test_gains_json_roundtrip(tmp_path):
    path = tmp_path / "K.json"
    path.write_text(json.dumps(K_STAR.to_dict()))
    assert mp.PIGains.from_json(path) == K_STAR
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match="gains: .* is not valid JSON"):
        mp.PIGains.from_json(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="gains: cannot read"):
        mp.PIGains.from_json(tmp_path / "missing.json")


def test_check_fits_names_the_argument(uav):
    with pytest.raises(ValueError, match="K: KP has shape \\(1, 2\\)"):
        mp.certify(uav, mp.PIGains([[1.0, 2.0]], [[1.0, 2.0]]))


def test_box_default_samples_include_corners_edges_and_origin():
    box = mp.Box([-1, -2], [1, 2])
    pts = box.grid()
    for corner in box.corners():
        assert np.any(np.all(np.isclose(pts, corner), axis=1))
    assert np.any(np.all(np.isclose(pts, 0.0), axis=1))  # odd count per axis
    assert box.samples[0] % 2 == 1
    # edges: every sample of axis 0 appears with e1 at its lower edge
    edge = pts[np.isclose(pts[:, 1], -2)]
    assert edge.shape[0] == box.samples[0]


def test_box_grid_is_ij_ordered():
    box = mp.Box([-1, -1], [1, 1], samples=(3, 2))
    np.testing.assert_allclose(box.grid(), [[-1, -1], [-1, 1], [0, -1], [0, 1], [1, -1], [1, 1]])


@pytest.mark.parametrize(
    "lo, hi, message",
    [
        ([0.1, -1], [1, 1], "must contain the origin"),
        ([1, -1], [-1, 1], "axis 0 is empty or inverted"),
        ([-1, np.nan], [1, 1], "contains NaN"),
        ([-1], [1, 1], "lo has 1 entries but hi has 2"),
    ],
)
def test_box_errors(lo, hi, message):
    with pytest.raises(ValueError, match=message):
        mp.Box(lo, hi)


def test_box_samples_errors():
    with pytest.raises(ValueError, match="samples: need at least 2"):
        mp.Box([-1, -1], [1, 1], samples=1)
    with pytest.raises(ValueError, match="samples: expected 2 entries"):
        mp.Box([-1, -1], [1, 1], samples=(3, 3, 3))


def test_region_that_does_not_fit_the_plant(uav):
    with pytest.raises(ValueError, match="region: has 3 axes"):
        mp.certify(uav, K_STAR, mp.Box([-1, -1, -1], [1, 1, 1]))


def test_limits_validation():
    with pytest.raises(ValueError, match="u_min must be < u_max"):
        mp.Limits([1.0], [0.0])
    lim = mp.Limits.symmetric([1.0, 2.0], [0.5, 0.5])
    np.testing.assert_allclose(lim.saturate(np.array([3.0, -3.0])), [1.0, -2.0])
    assert mp.Limits.from_dict(lim.to_dict()).to_dict() == lim.to_dict()
