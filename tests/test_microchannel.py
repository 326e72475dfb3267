"""The JKR microchannel scene on the simulation layer: bookkeeping, the freeze rule
and the step limits."""

import math

import numpy as np
import pytest

from foulingjax.errors import StabilityError
from foulingjax.scenes.microchannel import MicrochannelScene, run_microchannel


def test_step_limits_and_ranges_are_refused_before_running():
    with pytest.raises(StabilityError, match="dt_fraction.*limit 0.1"):
        MicrochannelScene(dt_fraction=0.2).validate()
    with pytest.raises(ValueError, match="channel_radius must be at least two particle diameters"):
        MicrochannelScene(channel_radius=15e-6).validate()
    with pytest.raises(ValueError, match=r"volume_fraction must be in \(0, 0.3\]; got 0.5"):
        MicrochannelScene(volume_fraction=0.5).validate()


def test_short_run_conserves_particles_and_keeps_them_in_the_tube():
    s = MicrochannelScene(n_max=60, v_inj_max=0.12, channel_length=0.15e-3, adhesion_parameter=1500.0,
                          snapshots=0)
    r = run_microchannel(s)
    np.testing.assert_array_equal(r["n_injected"], r["n_in_channel"] + r["n_left"])
    # injected = flux x time x phi / particle volume over the tube section (R - a)^2
    a = 0.5 * s.particle_diameter
    t = r["v_inj"][-1] * s.channel_length / s.mean_velocity
    expected = s.volume_fraction * math.pi * (s.channel_radius - a) ** 2 * s.mean_velocity * t / (
        4.0 / 3.0 * math.pi * a**3)
    assert abs(r["n_injected"][-1] - expected) <= 1.5
    # no particle is outside the tube (the wall contact holds them in)
    pos = r["final_positions"]
    c = r["channel_center_yz"]
    ok = ~np.isnan(pos[:, 0])
    rad = np.hypot(pos[ok, 1] - c[0], pos[ok, 2] - c[1])
    assert ok.sum() == r["n_in_channel"][-1] > 0
    assert np.all(rad <= s.channel_radius - a * 0.9)
