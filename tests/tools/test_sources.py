"""The daemon reads every driver through one contract: a CAN log and a tlog replayed, read alike."""

from __future__ import annotations

from alphanav.drivers.base import LinkState
from alphanav.tools.bench.change_indication import paths
from alphanav.tools.daemon.config import sources
from alphanav.tools.daemon.sources import open_replay
from alphanav.tools.replay import default_config


def test_a_can_and_a_mavlink_replay_report_the_same_health_and_counters() -> None:
    can_log, tlog, _ = paths()
    infos = sources(default_config(can=True, mavlink=True))
    assert sorted(i.type for i in infos) == ["can", "mavlink"]
    srcs = [open_replay(i, can_log if i.type == "can" else tlog) for i in infos]
    try:
        for s in srcs:
            assert s.state() == LinkState.REPLAY.value and not s.ended
        for s in srcs:
            for _ in range(100_000):
                if not s.poll(0.0) and s.ended:
                    break
        keys = []
        for s in srcs:
            h = s.health()
            assert h.link is LinkState.ENDED and s.ended and s.state() == "ended"
            assert h.frames > 50 and h.opens == 1 and h.failures == 0 and h.last_error == ""
            c = s.counters()
            assert c["frames"] == h.frames and c["rejected"] == h.rejected_total
            keys.append({k for k in c if "." not in k} - set(h.counts))
        assert keys[0] == keys[1] == {"frames", "rejected", "ignored", "link_opens", "link_failures", "link_stalls"}
    finally:
        for s in srcs:
            s.close()
