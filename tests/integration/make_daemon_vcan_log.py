"""Writes ``tests/integration/data/daemon_vcan.log``, the candump log the daemon's vcan0 test plays.

``python -m tests.integration.make_daemon_vcan_log``. A short ``car-figure8`` run with the demo's sensors at a
200 Hz IMU rate (six alphanav.dbc frames per epoch, GPS at 10 Hz), with the log's time stamps spread out
``STRETCH`` times (one epoch every 20 ms of log time): canplayer paces by them, and under the VM's emulation the
daemon reads a few hundred frames a second (a faster player overflows the socket's receive buffer, and the
kernel drops frames). The samples are timed by the sensor's own time stamps in the frames, which stay as they
were: the stretch changes no state.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

LOG = Path(__file__).parent / "data" / "daemon_vcan.log"
RATE_HZ, DURATION_S, SEED = 200.0, 2.5, 21
STRETCH = 4


def _stretched(line: str, t0: float) -> str:
    stamp, rest = line[1:].split(")", 1)
    return f"({t0 + (float(stamp) - t0) * STRETCH:.6f}){rest}"


def main() -> None:
    # Imported here: the vcan test imports LOG in the VM, where the simulator's scipy.signal costs half a minute.
    from alphanav.tools.daemon.demo import demo_errors
    from alphanav.tools.sim import Simulator
    from alphanav.tools.sim.files import write_run

    sim = Simulator("car-figure8", duration_s=DURATION_S, seed=SEED, errors=demo_errors(), rate_hz=RATE_HZ)
    with tempfile.TemporaryDirectory() as tmp:
        write_run(sim, Path(tmp), formats=("log",))
        lines = (Path(tmp) / "sim.log").read_text().splitlines()
    t0 = float(lines[0][1:].split(")", 1)[0])
    LOG.parent.mkdir(parents=True, exist_ok=True)
    LOG.write_text("".join(_stretched(line, t0) + "\n" for line in lines))
    print(f"wrote {LOG} ({LOG.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
