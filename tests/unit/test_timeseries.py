"""The period fit recovers known damped oscillations under noise and drift."""

import numpy as np
import pytest

from flecsph.analytic.timeseries import damped_sinusoid_fit


@pytest.mark.parametrize("period,damping", [(7.75, 0.0), (7.75, 0.05), (1.3, 0.2)])
def test_recovers_period_with_noise_and_trend(period, damping):
    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 3.2 * period, 600)
    y = 2.0 + 0.01 * t + 0.3 * np.exp(-damping * t) * np.cos(2 * np.pi * t / period + 0.7)
    y += rng.normal(0.0, 0.01, t.size)
    fit = damped_sinusoid_fit(t, y)
    assert abs(fit.period - period) < 3e-3 * period, fit
    assert abs(fit.damping - damping) < 0.02 + 0.1 * damping
    assert fit.period_error < 5e-3 * period
    # the error estimate is honest: the true period within 4 sigma
    assert abs(fit.period - period) < 4 * fit.period_error + 1e-12


def test_short_record_beats_fft_resolution():
    t = np.linspace(0.0, 2.5 * 7.75, 300)  # 2.5 periods: an FFT bin is 40% of the frequency
    y = np.sin(2 * np.pi * t / 7.75)
    fit = damped_sinusoid_fit(t, y)
    assert abs(fit.period / 7.75 - 1) < 1e-6
