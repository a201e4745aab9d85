"""clover_model.biquad against scipy.signal, which it replaces on the running stack's paths."""
import math

import numpy as np
import pytest
from scipy import signal

from clover_model import biquad

pytestmark = pytest.mark.fast

# the cutoffs and rates the stack uses: the BNO055 fusion (62.5 Hz) and capture (250 Hz) low-pass
# at its 1 kHz internal rate, the detector's tables at 50 kHz, a slow 1 Hz tilt filter
CASES = [(62.5, 1000.0), (250.0, 1000.0), (62.5, 50_000.0), (250.0, 50_000.0), (1.0, 1000.0)]


@pytest.mark.parametrize('fc, fs', CASES)
def test_butterworth_design_and_rest_state_match_scipy(fc, fs):
    ours, theirs = biquad.butter2_lowpass(fc, fs), signal.butter(2, fc, fs=fs, output='sos')
    assert ours.shape == (1, 6)
    # a few ulp of coefficients of magnitude <= 2: the two designs take different float paths
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-15)
    # the rest state under a unit input: the same within 1e-11 (a 50 kHz section's states are ~1e3x its b)
    np.testing.assert_allclose(biquad.steady_state(ours), signal.sosfilt_zi(theirs), rtol=1e-11, atol=1e-12)


def test_butterworth_refuses_a_cutoff_at_or_above_nyquist():
    with pytest.raises(ValueError):
        biquad.butter2_lowpass(500.0, 1000.0)


def test_sosfilt_is_bit_identical_to_scipy_for_the_same_coefficients():
    rng = np.random.default_rng(1)
    sos = signal.butter(2, 62.5, fs=1000.0, output='sos')
    x = rng.normal(size=(500, 3))
    zi = signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
    y0, z0 = signal.sosfilt(sos, x, axis=0, zi=zi)
    y1, z1 = biquad.sosfilt(sos, x, axis=0, zi=zi)
    assert np.array_equal(y0, y1) and np.array_equal(z0, z1) and z1.shape == (1, 2, 3)
    table = rng.normal(size=(7, 300))       # along axis 1, no state (the detector's tables)
    assert np.array_equal(signal.sosfilt(sos, table, axis=1), biquad.sosfilt(sos, table, axis=1))


def test_resonator_bilinear_and_lfilter_match_scipy():
    w, tau, fs = 2 * math.pi * 300.0, 0.1 / 3, 10_000.0      # the plate mode of clover_sim.mechanics
    num, den = (w, 0.0), (1.0, 2.0 / tau, 1.0 / tau ** 2 + w * w)
    b, a = biquad.bilinear2(num, den, fs)
    b0, a0 = signal.bilinear(list(num), list(den), fs=fs)
    np.testing.assert_allclose(b, b0, rtol=1e-14, atol=0)
    np.testing.assert_allclose(a, a0, rtol=1e-14, atol=0)
    x = np.random.default_rng(2).normal(size=5000)
    assert np.array_equal(biquad.lfilter(b0, a0, x), signal.lfilter(b0, a0, x))
