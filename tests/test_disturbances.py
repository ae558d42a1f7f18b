import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mimopi.disturbances import (
    BandLimitedNoise,
    FromCallable,
    Pulse,
    Sinusoid,
    Step,
    Sum,
    Zero,
    as_disturbance,
)


def numeric_derivative(d, t, h=1e-6):
    return (d.value(t + h) - d.value(t - h)) / (2 * h)


def test_paper_sinusoid_is_the_papers_disturbance():
    d = Sinusoid.paper()
    t = np.array([0.0, 1.0, 7.3, 40.0])
    np.testing.assert_allclose(
        d.value(t), np.column_stack([0.1 * np.sin(0.15 * t), 0.1 * np.cos(0.15 * t)]), atol=1e-16
    )
    np.testing.assert_allclose(
        d.derivative(t), np.column_stack([0.015 * np.cos(0.15 * t), -0.015 * np.sin(0.15 * t)]), atol=1e-16
    )
    assert d.value(0.0).shape == (2,) and d.l == 2


SMOOTH = [
    Sinusoid([0.3, -0.2], [1.1, 0.4], phase=[0.2, 1.0], offset=[0.1, 0.0]),
    Pulse([0.5, 0.2], start=1.0, width=3.0),
    BandLimitedNoise([0.2, 0.1], bandwidth=2.0, seed=4),
    Step([1.0, -2.0], time=2.0, rise_time=1.5),
]


@pytest.mark.parametrize("d", SMOOTH, ids=lambda d: type(d).__name__)
@settings(max_examples=40, deadline=None)
@given(t=st.floats(0.0, 30.0))
def test_analytic_derivative_matches_finite_differences(d, t):
    # away from the kinks of the step ramp (its derivative jumps there)
    if isinstance(d, Step) and min(abs(t - b) for b in d.breakpoints) < 1e-4:
        return
    if isinstance(d, Pulse) and min(abs(t - b) for b in d.breakpoints) < 1e-4:
        return
    # central differences with h = 1e-6: rounding of w (eps |w| / h ~ 1e-10) and of t +- h
    # (ulp(30) / 2h ~ 2e-9 of |dw/dt| < 1) dominate the h^2 truncation; observed at most 1.4e-9
    np.testing.assert_allclose(d.derivative(t), numeric_derivative(d, t), rtol=0, atol=1e-8)


def test_pulse_is_zero_outside_its_window_and_has_its_closed_form_energy():
    d = Pulse([0.5, 0.2], start=1.0, width=3.0)
    np.testing.assert_array_equal(d.value([0.0, 0.99, 4.01, 10.0]), 0.0)
    np.testing.assert_allclose(d.value(2.5), [0.5, 0.2])  # peak in the middle
    t = np.linspace(1.0, 4.0, 20001)
    energy = np.trapezoid(np.sum(d.derivative(t) ** 2, axis=1), t)
    assert energy == pytest.approx(d.derivative_energy, rel=1e-7)
    assert d.derivative_energy == pytest.approx((0.25 + 0.04) * np.pi**2 / 6.0)


def test_step_without_rise_time_has_a_jump_and_no_regular_derivative():
    d = Step(0.3, time=5.0).bind(2)
    np.testing.assert_array_equal(d.value([4.999, 5.0, 6.0]), [[0, 0], [0.3, 0.3], [0.3, 0.3]])
    np.testing.assert_array_equal(d.derivative([4.0, 5.0, 6.0]), 0.0)
    assert d.breakpoints == (5.0,)
    assert len(d.jumps) == 1 and d.jumps[0][0] == 5.0
    ramp = Step(0.3, time=5.0, rise_time=2.0).bind(1)
    assert ramp.jumps == ()
    np.testing.assert_allclose(ramp.derivative(6.0), [0.15])
    np.testing.assert_allclose(ramp.value([6.0, 8.0]), [[0.15], [0.3]])


def test_band_limited_noise_is_reproducible_and_band_limited():
    a = BandLimitedNoise(0.2, bandwidth=3.0, seed=11).bind(2)
    b = BandLimitedNoise(0.2, bandwidth=3.0, seed=11).bind(2)
    c = BandLimitedNoise(0.2, bandwidth=3.0, seed=12).bind(2)
    t = np.linspace(0, 50, 777)
    np.testing.assert_array_equal(a.value(t), b.value(t))
    np.testing.assert_array_equal(a.derivative(t), b.derivative(t))
    assert np.abs(a.value(t) - c.value(t)).max() > 1e-2
    # each channel: frequencies in (0, bandwidth], mean square std^2 (sum of a^2/2 over components)
    assert a._freq.min() > 0 and a._freq.max() <= 3.0
    np.testing.assert_allclose(np.sum(a._amp**2, axis=1) / 2, 0.2**2)
    # |dw/dt| <= bandwidth * sum |a| (Bernstein's inequality for this sum of sinusoids)
    assert np.abs(a.derivative(t)).max() <= 3.0 * np.sum(a._amp[0]) + 1e-12


def test_unbound_noise_needs_its_channels():
    d = BandLimitedNoise(0.1, 1.0, seed=0)
    with pytest.raises(ValueError, match="channels"):
        d.value(0.0)
    assert d.bind(3).value(1.0).shape == (3,)


def test_callable_with_numeric_derivative():
    d = FromCallable(lambda t: [np.sin(2 * t), t**2]).bind(2)
    assert d.analytic_derivative is False
    t = np.array([0.3, 1.7, 12.0])
    np.testing.assert_allclose(d.derivative(t), np.column_stack([2 * np.cos(2 * t), 2 * t]), rtol=1e-8, atol=1e-9)
    exact = FromCallable(lambda t: [np.sin(2 * t)], derivative=lambda t: [2 * np.cos(2 * t)]).bind(1)
    np.testing.assert_allclose(exact.derivative(t)[:, 0], 2 * np.cos(2 * t))


def test_callable_errors_are_one_line_and_name_the_disturbance():
    with pytest.raises(ValueError, match=r"^disturbance: w\(0\) raised ZeroDivisionError"):
        FromCallable(lambda t: 1 / t).bind(1)
    with pytest.raises(ValueError, match="returns 3 values, the plant has 2"):
        FromCallable(lambda t: [0.0, 0.0, 0.0]).bind(2)
    with pytest.raises(TypeError, match="^disturbance:"):
        FromCallable(42)
    with pytest.raises(ValueError, match="^amplitude:"):
        Sinusoid([1.0, 2.0, 3.0], 1.0).bind(2)
    with pytest.raises(ValueError, match="^width:"):
        Pulse(1.0, 0.0, 0.0)


def test_sum_adds_values_and_merges_breakpoints():
    s = (Sinusoid(0.1, 1.0) + Step(0.2, time=3.0)).bind(1)
    assert isinstance(s, Sum) and s.breakpoints == (3.0,)
    np.testing.assert_allclose(s.value(4.0), [0.1 * np.sin(4.0) + 0.2])
    np.testing.assert_allclose(s.derivative(4.0), [0.1 * np.cos(4.0)])


def test_as_disturbance(uav):
    d = as_disturbance("plant", 2, uav)
    np.testing.assert_allclose(d.value(3.0), Sinusoid.paper().value(3.0))
    for none in (None, 0):
        z = as_disturbance(none, 2, uav)
        assert isinstance(z, Zero) and z.value(1.0).shape == (2,) and not z.value(1.0).any()
    assert isinstance(as_disturbance(lambda t: [t, 0.0], 2), FromCallable)
    with pytest.raises(ValueError, match="^disturbance:"):
        as_disturbance("wind", 2, uav)
    with pytest.raises(TypeError, match="^disturbance:"):
        as_disturbance([1, 2], 2, uav)


def test_chirp_kernel_harmonic_atoms_and_row_slices_match_the_direct_evaluation():
    # A Fourier basis (omega_k = k pi / T, falsify's linear worst case) is evaluated from the powers of one phasor;
    # a kernel's rows are slices of its prepared arrays. Both against chirp_sum_eval's direct sin and cos.
    from mimopi.disturbances import ChirpKernel, ChirpSumBatch, chirp_sum_eval

    rng = np.random.default_rng(3)
    batch = ChirpSumBatch.zeros(6, 35, 2)
    batch.amplitude[:] = rng.normal(size=batch.amplitude.shape)
    batch.phase[:] = rng.uniform(0.0, 2.0 * np.pi, batch.phase.shape)
    batch.frequency[:] = np.pi * np.arange(1, 36) / 30.3
    kernel = ChirpKernel(batch.params())
    assert kernel.harmonic
    t = np.linspace(0.0, 30.3, 301)
    theta = batch.frequency[:, None, :] * t[None, :, None]  # the direct sum, written out
    w = np.einsum("ntk,nkl->ntl", np.sin(theta), batch.amplitude * np.cos(batch.phase)) + np.einsum(
        "ntk,nkl->ntl", np.cos(theta), batch.amplitude * np.sin(batch.phase)
    )
    omega = batch.frequency[:, None, :]
    w_dot = np.einsum("ntk,nkl->ntl", omega * np.cos(theta), batch.amplitude * np.cos(batch.phase)) - np.einsum(
        "ntk,nkl->ntl", omega * np.sin(theta), batch.amplitude * np.sin(batch.phase)
    )
    got, got_dot = kernel(t)
    assert (
        np.abs(got - w).max() < 1e-12 * np.abs(w).max() and np.abs(got_dot - w_dot).max() < 1e-12 * np.abs(w_dot).max()
    )
    assert np.array_equal(chirp_sum_eval(t, batch.params())[0], got)
    rows = np.array([4, 1])
    each = rng.uniform(0.0, 30.0, (2, 1))
    assert np.allclose(kernel.take(rows)(each)[0], ChirpKernel(batch.take(rows).params())(each)[0], rtol=0, atol=0)
    assert not ChirpKernel(batch.take(slice(0, 2)).padded(36).params()).harmonic  # a zero-frequency pad breaks it
