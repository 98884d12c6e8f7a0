"""The wedge summary's pressure filter (`warpsph.analysis.wedge.moving_average`): it keeps a spray-root-like pulse
and removes acoustic ringing, so a filtered peak is the pulse's."""

import numpy as np

from warpsph.analysis.wedge import FILTER_WINDOW, moving_average


def test_the_filter_keeps_the_pulse_and_removes_the_ringing():
    t = np.arange(0.0, 2e-3, 2e-6)  # the GPU runs' probe interval
    pulse = 30e6 * np.exp(-0.5 * ((t - 1e-3) / 1e-4) ** 2)  # 0.2 ms wide at about 60 % of its peak
    ringing = 20e6 * np.sin(2 * np.pi * t / 15e-6)
    raw = pulse + ringing
    filtered = moving_average(t, raw)
    assert raw.max() > 1.5 * pulse.max()  # the raw peak is the ringing's
    assert abs(filtered.max() / pulse.max() - 1.0) < 0.05
    assert abs(t[np.argmax(filtered)] - 1e-3) < 2e-5
    np.testing.assert_allclose(moving_average(t, np.full_like(t, 3.0)), 3.0)  # the ends average what they have
    assert FILTER_WINDOW == 5e-5
