"""The highest CAN frame rate the daemon reads whole on a slow CPU: canplayer onto ``vcan0`` at several paces.

``python -m alphanav.tools.bench.vcan_rate [--paces 1,2,4] [--buffers 0,4194304] [--play-s 8] [--out FILE]``

A simulated 1 kHz ``car-figure8`` log of the demo's sensors (six alphanav.dbc frames an epoch, GPS at 10 Hz:
about 6,050 frames/s) is played by can-utils ``canplayer`` onto ``vcan0`` with its time stamps stretched by
each pace (pace 2: half the frame rate), for ``--play-s`` seconds of playing, while the daemon (its own
:class:`~tools.daemon.daemon.Daemon`, the CAN-only ``can-sensor-unit.toml`` example on ``vcan0``, no Zenoh)
reads it. Every (buffer, pace) pair is one run of a fresh daemon in the same process. Once the player has ended and
every frame played is accounted for (read, or counted as dropped by the kernel), the daemon is stopped and its
counters read: frames read, the frames
the kernel dropped (``kernel_overflow``), the decoder's sequence gaps, lost and incomplete epochs, the daemon's
queue drops, the states, and the losses the daemon noted for its health bit ``input_dropped``. A run is *whole*
when every frame played was read and nothing was dropped or lost.
``--buffers`` are ``[can.bus] receive_buffer_bytes`` values (0: the kernel's default, ``rmem_default``).

Where this kernel has no CAN (the development and CI machines), the runs happen inside the vcan VM
(:mod:`tools.vcan_vm`: Debian's kernel under qemu's software emulation, a CPU far slower than the host's, the
stand-in for a small board), as the VM test stage runs its tests; the log is made on the host first. On a board,
create ``vcan0`` (``ip link add dev vcan0 type vcan && ip link set up vcan0``, as root) and run with ``--here``.

The figures: per run, the offered rate (frames / the log's span), the rate canplayer achieved (frames / its
wall time: under emulation it can fall behind its log), and the daemon's read rate (frames read / the time from
the start of playing until every frame was accounted for, to 0.25 s). Above the sustainable rate the read rate
is the daemon's read capacity; a larger receive buffer does not raise it but holds a longer burst above it (about
the buffer's frames divided by the excess rate), so the result depends on ``--play-s``.
Under the VM the figures also depend on the host's load: the load averages of the host and of the guest are
recorded.
"""

from __future__ import annotations

import argparse
import dataclasses
import errno
import gc
import json
import logging
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

CHANNEL = "vcan0"
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "can-sensor-unit.toml"
SCENARIO = "car-figure8"
#: An epoch's frames may take this long to arrive (the shipped 50 ms is not enough where canplayer, sharing an
#: emulated CPU with the daemon, stalls inside an epoch; 0.2 s stays below the 8-bit counter's wrap at 1 kHz).
EPOCH_TIMEOUT_S = 0.2
POLL_S = 0.25  # how often the daemon's counters are read while the player plays
DONE_GUARD_S = 300.0  # longest wait for the daemon to account for every frame after the player ended
LOSS_KEYS = ("kernel_dropped", "lost_epochs", "sequence_gap", "incomplete_epoch", "queue_dropped")


def has_can() -> bool:
    """Whether this kernel has SocketCAN (``socket(AF_CAN, ...)`` does not fail with errno 97) and vcan0 exists."""
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError as exc:
        if exc.errno == errno.EAFNOSUPPORT:
            return False
        raise
    return Path(f"/sys/class/net/{CHANNEL}").exists()


def _demo(play_s: float) -> Any:
    """The demo's simulation (``car-figure8``, seed and sensors of the demo, 1 kHz) for ``play_s`` seconds: its
    simulator writes the log, its truth gives the daemon's initial state (no levelling second: states from the
    first epoch, so that the estimator's work is part of every run however short its sensor time)."""
    from alphanav.tools.daemon.demo import Demo

    return Demo(race_s=play_s + 0.01, scenario=SCENARIO)


def make_log(play_s: float, path: Path) -> None:
    """The 1 kHz log, ``play_s`` seconds of it (the longest any pace plays), as a candump file."""
    from alphanav.tools.sim.files import write_run

    with tempfile.TemporaryDirectory() as tmp:
        write_run(_demo(play_s).simulator, Path(tmp), formats=("log",))
        path.write_text((Path(tmp) / "sim.log").read_text())


def _stamp(line: str) -> float:
    return float(line[1 : line.index(")")])


def paced(lines: list[str], pace: float, play_s: float) -> list[str]:
    """The log's lines with their time stamps stretched ``pace`` times, up to ``play_s`` of playing.

    The cut falls between two time stamps (an epoch's frames share one), so no epoch is cut in two.
    """
    t0 = _stamp(lines[0])
    out = []
    for line in lines:
        t = _stamp(line)
        if (t - t0) * pace >= play_s:
            break
        out.append(f"({t0 + (t - t0) * pace:.6f}){line[line.index(')') + 1 :]}")
    return out


def _config(buffer_bytes: int) -> Any:
    from alphanav.drivers.can.config import CanConfig
    from alphanav.tools.daemon.config import builtin, parse_config
    from alphanav.tools.daemon.demo import demo_errors, estimator_config

    text = EXAMPLE.read_text().replace('channel = "can0"', f'channel = "{CHANNEL}"')
    cfg = parse_config(text + "\n[pipeline]\npublish = false\n").config
    can = cfg.can[0]
    assert isinstance(can, CanConfig)  # the example's one source is a DBC-decoded CAN bus
    can = dataclasses.replace(
        can,
        signals=can.signals.with_triads(epoch_timeout_s=EPOCH_TIMEOUT_S),
        bus=dataclasses.replace(can.bus, receive_buffer_bytes=buffer_bytes),
    )
    # the estimator tuned to the demo's sensors, which the log's are
    return builtin(dataclasses.replace(cfg, can=(can,), estimator=estimator_config(demo_errors())))


def run_one(
    lines: list[str], pace: float, buffer_bytes: int, play_s: float, work: Path, initial: Any
) -> dict[str, Any]:
    """One run: a fresh daemon on vcan0, canplayer plays the paced log, then the daemon's counters."""
    from alphanav.tools.daemon.daemon import Daemon
    from alphanav.tools.daemon.sdnotify import Notifier
    from alphanav.tools.daemon.sources import Source, open_live

    played = paced(lines, pace, play_s)
    log = work / f"pace-{pace:g}.log"
    log.write_text("\n".join(played) + "\n")
    span_s = _stamp(played[-1]) - _stamp(played[0])
    opened: list[Source] = []

    def open_source(info: Any) -> Source:
        src = open_live(info)
        opened.append(src)
        return src

    daemon = Daemon(_config(buffer_bytes), notifier=Notifier({}), open_source=open_source, initial=initial)
    daemon.start()
    gc.collect()
    gc.freeze()  # as `alphanav run` does after its start
    try:
        t_play = time.monotonic()
        player = subprocess.Popen(["canplayer", "-I", str(log), f"{CHANNEL}=can0"])
        t_player = t_done = t_tick = t_play
        src = opened[0]
        while True:
            time.sleep(POLL_S)
            now = time.monotonic()
            if now - t_tick >= daemon.config.pipeline.status_period_s:  # what `alphanav run`'s supervisor does
                daemon.tick(now)
                t_tick = now
            if player.poll() is None:
                t_player = now
                continue
            health = src.health()
            # every frame played is either read (counted when decoded) or dropped by the kernel
            if health.frames + int(health.counts.get("kernel_dropped", 0)) >= len(played):
                t_done = now
                break
            if now - t_player > DONE_GUARD_S:
                break
        rc = player.wait()
        rc = player.wait()
    finally:
        daemon.stop("end")
        gc.unfreeze()
    health = opened[0].health()
    counters = daemon.status().counters[opened[0].name]
    rejected = dict(health.rejected)
    bus = health.detail.get("bus")
    result = {
        "pace": pace,
        "buffer_bytes_asked": buffer_bytes,
        "buffer_bytes_kernel": bus["receive_buffer_bytes"] if isinstance(bus, dict) else None,
        "frames_played": len(played),
        "offered_fps": round(len(played) / span_s, 1),
        "player_fps": round(len(played) / max(t_player - t_play, 1e-9), 1),
        "player_rc": rc,
        "frames_read": health.frames,
        "read_fps": round(health.frames / max(t_done - t_play, 1e-9), 1),
        "accounted_after_s": round(t_done - t_player, 2),
        "kernel_dropped": int(health.counts.get("kernel_dropped", 0)),
        "lost_epochs": int(health.counts.get("lost_epochs", 0)),
        "sequence_gap": int(rejected.get("sequence_gap", 0)),
        "incomplete_epoch": int(rejected.get("incomplete_epoch", 0)),
        "queue_dropped": int(counters.get("queue_dropped", 0)),
        "rejected": rejected,
        "states": daemon.pipeline.states,
        # the losses the processing thread noted (each sets the health bit input_dropped for the hold after it)
        "losses_noted": daemon.pipeline.input_dropped[0],
    }
    result["whole"] = rc == 0 and result["frames_read"] == len(played) and not any(result[k] for k in LOSS_KEYS)
    return result


def python_loop_s() -> float:
    """CPU seconds this process takes for a fixed pure-Python loop (best of 3): the guest's against the host's says
    how much slower the emulated CPU is (a stated figure, to set beside a board's assumed ratio). CPU time, so that
    the host's other jobs do not count on the host; in the guest they do (a vCPU the host holds back is time the
    guest's clock sees pass), which is the slowness the daemon in the guest met."""
    best = float("inf")
    for _ in range(3):
        t0 = time.process_time()
        total = 0
        for i in range(1_000_000):
            total += i * i
        best = min(best, time.process_time() - t0)
    return round(best, 4)


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def measure(log: Path, paces: list[float], buffers: list[int], play_s: float) -> dict[str, Any]:
    """Every (buffer, pace) run here (the kernel has CAN), in that order; the summary per buffer."""
    logging.getLogger("alphanav").setLevel(logging.ERROR)  # a run above the rate warns of its drops, by design
    lines = [line for line in log.read_text().splitlines() if line]
    runs = []
    initial = _demo(play_s).initial_state()
    with tempfile.TemporaryDirectory() as tmp:
        for buffer_bytes in buffers:
            for pace in paces:
                r = run_one(lines, pace, buffer_bytes, play_s, Path(tmp), initial)
                r["load_avg"] = _load()
                runs.append(r)
                print(_row(r), flush=True)
    summary = {}
    for buffer_bytes in buffers:
        mine = [r for r in runs if r["buffer_bytes_asked"] == buffer_bytes]
        whole = [r["offered_fps"] for r in mine if r["whole"]]
        lossy = [r for r in mine if not r["whole"]]
        fastest = max(mine, key=lambda r: r["offered_fps"], default=None)
        summary[str(buffer_bytes)] = {
            "highest_whole_fps": max(whole) if whole else None,
            "lowest_lossy_fps": min((r["offered_fps"] for r in lossy), default=None),
            # the daemon's read rate where the most was offered: its capacity if that run was saturated
            "read_fps_at_fastest": fastest["read_fps"] if fastest is not None else None,
        }
    return {"play_s": play_s, "epoch_timeout_s": EPOCH_TIMEOUT_S, "runs": runs, "summary": summary}


HEADER = "buffer(kernel)  pace  offered/s  played/s  read/s  played    read  k.drop  gaps  lost  whole"


def _row(r: dict[str, Any]) -> str:
    return (
        f"{r['buffer_bytes_kernel']!s:>14} {r['pace']:>5g} {r['offered_fps']:>10.0f} {r['player_fps']:>9.0f}"
        f" {r['read_fps']:>7.0f} {r['frames_played']:>7} {r['frames_read']:>7} {r['kernel_dropped']:>7}"
        f" {r['sequence_gap']:>5} {r['lost_epochs']:>5}  {'yes' if r['whole'] else 'no'}"
    )


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m alphanav.tools.bench.vcan_rate", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--paces", default="4,6,8,12,16,24,32", help="log time stretch factors (1: 1 kHz)")
    parser.add_argument("--buffers", default="0,4194304", help="receive_buffer_bytes values (0: the default)")
    parser.add_argument("--play-s", type=float, default=8.0, help="seconds of playing per run (8)")
    parser.add_argument("--out", type=Path, help="also write the JSON result here")
    parser.add_argument("--here", action="store_true", help="run here (this kernel has CAN and vcan0)")
    parser.add_argument("--log", type=Path, help=argparse.SUPPRESS)  # the host's log, given to the guest
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds before the VM is killed (1800)")
    args = parser.parse_args(argv)
    paces, buffers = _floats(args.paces), [int(b) for b in _floats(args.buffers)]
    if args.here or args.log is not None:
        if not has_can():
            print(f"vcan_rate: this kernel has no SocketCAN or no {CHANNEL}", file=sys.stderr)
            return 2
        with tempfile.TemporaryDirectory() as tmp:
            log = args.log or Path(tmp) / "sim.log"
            if args.log is None:
                make_log(args.play_s, log)
            loop_start_s = python_loop_s()  # before any run, and again after them (the host's load moves it)
            print(f"load average {_load()}\n{HEADER}", flush=True)
            result = measure(log, paces, buffers, args.play_s)
        result["where"] = "here" if args.log is None else "vcan VM (qemu TCG, -cpu max)"
        result["python_loop_s"] = [loop_start_s, python_loop_s()]
        result["load_avg_guest_end"] = _load()
        text = json.dumps(result, indent=1)
        if args.out is not None:
            args.out.write_text(text + "\n")
        print(json.dumps(result["summary"], indent=1))
        return 0
    return _in_vm(args, paces, buffers)


def _in_vm(args: argparse.Namespace, paces: list[float], buffers: list[int]) -> int:
    """Make the log here, then run the measurement inside the vcan VM (a clone's development tool)."""
    try:
        from alphanav.tools.vcan_vm import VmError, run_in_vm
    except ImportError:
        print(
            "vcan_rate: this kernel has no CAN and the vcan VM (tools/vcan_vm.py) runs from a clone only; "
            "on a board, create vcan0 and pass --here",
            file=sys.stderr,
        )
        return 2
    from alphanav.tools.cache import cache_dir

    work = cache_dir() / "vcan-rate"
    work.mkdir(parents=True, exist_ok=True)
    log, out = work / "sim.log", (args.out or work / "result.json").resolve()
    t0 = time.monotonic()
    host_loop_s = python_loop_s()
    make_log(args.play_s, log)
    print(
        f"vcan_rate: log of {args.play_s:g} s at 1 kHz made in {time.monotonic() - t0:.1f} s; host load {_load()}",
        file=sys.stderr,
    )
    cmd = [
        sys.executable,
        "-m",
        "alphanav.tools.bench.vcan_rate",
        "--log",
        str(log),
        "--out",
        str(out),
        "--paces",
        ",".join(f"{p:g}" for p in paces),
        "--buffers",
        ",".join(map(str, buffers)),
        "--play-s",
        f"{args.play_s:g}",
    ]
    try:
        rc = run_in_vm(cmd, timeout_s=args.timeout)
    except VmError as exc:
        print(f"vcan_rate: {exc}", file=sys.stderr)
        return 2
    if rc == 0 and out.exists():
        result = json.loads(out.read_text())
        result["load_avg_host_end"] = _load()
        result["python_loop_s_host"] = host_loop_s
        result["guest_slowdown"] = [round(t / host_loop_s, 1) for t in result["python_loop_s"]]
        print(
            f"vcan_rate: the guest ran a Python loop {result['guest_slowdown']} times slower than the host "
            "(before its runs, after them)",
            file=sys.stderr,
        )
        out.write_text(json.dumps(result, indent=1) + "\n")
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
