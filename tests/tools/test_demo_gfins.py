"""The built-in demo in GFINS (``alphanav run --demo --demo-mode GFINS``, issue 15): its configuration validates,
and what its sender puts on the bus is what its CAN source decodes, into an estimator that follows the race."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.drivers.can.decoder import CanDecoder
from alphanav.estimator import earth
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import AccelArraySample
from alphanav.estimator.state import Mode
from alphanav.tools.daemon.config import builtin, sources
from alphanav.tools.daemon.demo import DEMO_ARRAY, Demo


def test_the_gfins_demo_decodes_its_own_frames_and_follows_the_race() -> None:
    demo = Demo(race_s=1.0, mode="GFINS")
    cfg = builtin(demo.config()).config
    assert cfg.estimator.mode is Mode.GFINS and cfg.estimator.accel_array == DEMO_ARRAY
    assert [sorted(i.kinds) for i in sources(cfg)] == [["accel_array"], ["gps"]]
    decoder = CanDecoder(cfg.can[0])
    encoder = demo.can_encoder()
    est = Estimator(cfg.estimator, initial=demo.initial_state())
    last = None
    n = 0
    for chunk in demo.simulator.chunks(0.25):
        frames = sorted(encoder.encode(chunk), key=lambda t: t.key())
        out: list = []
        for f in frames:
            decoder.feed(f.item, f.time_s, out)
        for s in out:
            assert isinstance(s, AccelArraySample) and len(s.f_k) == 6
            n += 1
            last = est.step(s) or last
    assert n == 1000 and decoder.rejections.snapshot() == {}
    assert last is not None
    tr = demo.trajectory.evaluate(np.array([last.time]))
    err = earth.ned_offset(float(tr.lat[0]), float(tr.lon[0]), float(tr.h[0]), last.lat, last.lon, last.height)
    # 1 s of the race from the true start, no GPS fix fed: measured 0.21 m
    assert np.linalg.norm(err) < 0.5, err


def test_an_unknown_demo_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="demo mode 'TINS': expected one of AAINS, GFINS"):
        Demo(race_s=1.0, mode="TINS")
