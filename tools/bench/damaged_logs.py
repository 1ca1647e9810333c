"""Damaged-log replays: what ``alphanav replay`` recovers from a log with a bad line, a damaged BLF, tlog garbage.

A simulated car-figure8 run is written as candump ``.log``, ``.blf`` and ``.tlog``; each case damages one of
them in a known way, replays it with the demo's settings (``alphanav replay`` without ``--config``) and compares
the states with the undamaged replay's: how many came out, how many are byte-identical to the undamaged ones,
the exit code. The targets: a bad line between two frames loses nothing (the same states byte for byte); a frame
line replaced by garbage loses at most that frame's epoch (one state of the 1 kHz stream).
``python -m alphanav.tools.bench.damaged_logs [--duration S]`` prints the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

Damage = Callable[[bytes], bytes]


def _insert_line(share: float, line: bytes) -> Damage:
    def damage(data: bytes) -> bytes:
        lines = data.splitlines(keepends=True)
        k = int(len(lines) * share)
        return b"".join([*lines[:k], line, *lines[k:]])

    return damage


def _replace_line(share: float, line: bytes) -> Damage:
    def damage(data: bytes) -> bytes:
        lines = data.splitlines(keepends=True)
        k = int(len(lines) * share)
        return b"".join([*lines[:k], line, *lines[k + 1 :]])

    return damage


def _flip(share: float) -> Damage:
    def damage(data: bytes) -> bytes:
        k = int(len(data) * share)
        return data[:k] + bytes([data[k] ^ 0xFF]) + data[k + 1 :]

    return damage


def _zeros(share: float, n: int) -> Damage:
    return lambda d: d[: int(len(d) * share)] + bytes(n) + d[int(len(d) * share) :]


#: (name, the file damaged, the damage, the least share of the undamaged states that must come out, identical?)
CASES: tuple[tuple[str, str, Damage, float, bool], ...] = (
    ("a garbage line between two frames", "sim.log", _insert_line(0.5, b"garbage\n"), 1.0, True),
    ("an invalid UTF-8 line", "sim.log", _insert_line(0.5, b"(1.0) vcan0 1\xff#00\n"), 1.0, True),
    ("a frame line replaced by garbage", "sim.log", _replace_line(0.5, b"#~~\n"), 0.0, False),
    ("a BLF byte flipped at 50 %", "sim.blf", _flip(0.5), 0.0, False),
    ("a BLF cut at 75 %", "sim.blf", lambda d: d[: int(len(d) * 0.75)], 0.0, False),
    ("300 zero bytes in the tlog at 30 %", "sim.tlog", _zeros(0.3, 300), 0.0, False),
)


def _replay(can_log: Path, tlog: Path) -> tuple[list[bytes], int, dict[str, Any]]:
    from alphanav.tools.daemon.config import builtin
    from alphanav.tools.replay import default_config, replay

    out = can_log.with_suffix(".states.jsonl")
    loaded = builtin(default_config(can=True, mavlink=True))
    result = replay(loaded, {"can": can_log, "mavlink": tlog}, out=out, progress=False)
    checks = {c.name: c.unreadable for c in result.checks}
    return out.read_bytes().splitlines(), result.exit_code, checks


def damaged_log_replays(*, duration_s: float = 20.0, seed: int = 3) -> dict[str, Any]:
    """Replay every case of :data:`CASES` against the undamaged replay; the figures per case."""
    from alphanav.tools.daemon.demo import demo_errors
    from alphanav.tools.sim import Simulator
    from alphanav.tools.sim.files import write_run

    cases: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="alphanav-damaged-") as tmp:
        clean_dir = Path(tmp) / "clean"
        sim = Simulator("car-figure8", duration_s=duration_s, seed=seed, errors=demo_errors(), rate_hz=1000.0)
        write_run(sim, clean_dir, formats=("log", "blf", "tlog"))
        clean = {can: _replay(clean_dir / can, clean_dir / "sim.tlog")[0] for can in ("sim.log", "sim.blf")}
        for name, target, damage, share, identical in CASES:
            case_dir = Path(tmp) / f"case{len(cases)}"
            case_dir.mkdir()
            can = "sim.blf" if target == "sim.blf" else "sim.log"
            files = {}
            for f in (can, "sim.tlog"):
                data = (clean_dir / f).read_bytes()
                (case_dir / f).write_bytes(damage(data) if f == target else data)
                files[f] = case_dir / f
            states, code, unreadable = _replay(files[can], files["sim.tlog"])
            undamaged = clean[can]
            same = len(set(states) & set(undamaged))
            cases.append(
                {
                    "case": name,
                    "file": target,
                    "states": len(states),
                    "undamaged_states": len(undamaged),
                    "recovered_share": len(states) / len(undamaged) if undamaged else 0.0,
                    "identical_states": same,
                    "identical": states == undamaged,
                    "lost_states": len(undamaged) - len(states),
                    "exit_code": code,
                    "unreadable": unreadable,
                    "passed": (states == undamaged) if identical else _lost_at_most_one_epoch(name, states, undamaged),
                    "min_share": share,
                }
            )
    return {"duration_s": duration_s, "cases": cases}


def _lost_at_most_one_epoch(name: str, states: list[bytes], undamaged: list[bytes]) -> bool | None:
    """The target of a replaced frame line: at most its epoch's state lost; no target for the other damage."""
    if name != "a frame line replaced by garbage":
        return None
    return len(undamaged) - len(states) <= 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("--duration", type=float, default=20.0, help="simulated run, s (default 20)")
    args = parser.parse_args(argv)
    print(json.dumps(damaged_log_replays(duration_s=args.duration), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
