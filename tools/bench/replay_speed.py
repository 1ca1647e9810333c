"""Replay speed against real time on a 1 kHz log, and where the time goes.

``python -m alphanav.tools.bench.replay_speed [--duration-s 30] [--repeats 3] [--can LOG --mavlink TLOG]`` prints JSON:
the wall time of ``alphanav replay`` (the replay function, no progress bar, no output file) on a simulated
``car-figure8`` run with the demo's sensors written as ``sim.log`` and ``sim.tlog`` (or on the given logs),
as a median of interleaved repeats, its speed against real time, and a split of one run: reading and decoding
the logs alone, and the estimator alone on the decoded samples in the replay's order. The remainder is the
pipeline (merging, counters, the emit). ``batch_split``: the batch replay's pieces in CPU microseconds per epoch
(:func:`batch_split`). The load average is recorded before and after: on a shared machine
quote the figures with it.

``with_out``: the per-frame replay and the batch replay (``alphanav replay --batch``, docs/replay-batch.md), each
writing every state to a file (``--out``), in interleaved rounds: their median wall times, speeds against real time,
the ratio, and whether the two files are byte-identical; the same with the CAN log written as a BLF (``_blf``,
the batch file compared with the per-frame one of the BLF). ``can_read_decode``: the CAN log alone read and decoded
(:class:`CanReplay` against :class:`BatchCanReplay`), and its frames written as a BLF (:class:`CanReplay` against
:class:`BatchLogReplay`), in frames per second, interleaved the same way.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import Sample


def simulated_logs(duration_s: float, out_dir: Path) -> tuple[Path, Path]:
    from alphanav.tools.daemon.demo import demo_errors
    from alphanav.tools.sim import Simulator
    from alphanav.tools.sim.files import write_run

    sim = Simulator("car-figure8", duration_s=duration_s, seed=3, errors=demo_errors(), rate_hz=1000.0)
    write_run(sim, out_dir, formats=("log", "tlog"))
    return out_dir / "sim.log", out_dir / "sim.tlog"


def _decoded(loaded: Any, files: dict[str, Path]) -> tuple[list[Sample], float]:
    """The samples of the logs in the replay's order (merged by receive time), and the time it took."""
    from alphanav.tools.daemon.config import sources
    from alphanav.tools.daemon.sources import open_replay
    from alphanav.tools.replay import arrivals

    t0 = time.perf_counter()
    srcs = [open_replay(info, files[info.name]) for info in sources(loaded.config)]
    samples = [s for _, _, s in arrivals(srcs)]
    for s in srcs:
        s.close()
    return samples, time.perf_counter() - t0


def bench(can: Path, mavlink: Path, *, repeats: int) -> dict[str, Any]:
    from alphanav.tools.daemon.config import builtin
    from alphanav.tools.replay import default_config, replay

    loaded = builtin(default_config(can=True, mavlink=True))
    files = {"can": can, "mavlink": mavlink}
    walls, span, states = [], 0.0, 0
    for _ in range(repeats):
        result = replay(loaded, files, progress=False)
        walls.append(result.wall_s)
        span, states = result.log_span_s, result.pipeline.states
    wall = statistics.median(walls)
    samples, decode_s = _decoded(loaded, files)
    est = Estimator(loaded.config.estimator)
    t0 = time.perf_counter()
    for s in samples:
        est.step(s)
    estimator_s = time.perf_counter() - t0
    return {
        "log_s": round(span, 3),
        "states": states,
        "replay_wall_s": {"median": round(wall, 3), "all": [round(w, 3) for w in walls]},
        "speed_x_real_time": round(span / wall, 2),
        "split_s": {
            "read_and_decode": round(decode_s, 3),
            "estimator": round(estimator_s, 3),
            "pipeline_and_rest": round(wall - decode_s - estimator_s, 3),
        },
        "estimator_us_per_state": round(estimator_s / max(1, states) * 1e6, 1),
        "samples": len(samples),
    }


def batch_vs_per_frame(can: Path, mavlink: Path, *, repeats: int) -> dict[str, Any]:
    """The per-frame and the batch replay with ``--out``, and the CAN decoding alone, in interleaved rounds."""
    import can as can_lib

    from alphanav.drivers.can.batch import BatchCanReplay, BatchLogReplay
    from alphanav.drivers.can.config import CanConfig
    from alphanav.drivers.can.decoder import CanDecoder
    from alphanav.drivers.can.logfiles import read_candump
    from alphanav.drivers.can.replay import CanReplay
    from alphanav.tools.daemon.config import builtin
    from alphanav.tools.replay import default_config, replay

    loaded = builtin(default_config(can=True, mavlink=True))
    files = {"can": can, "mavlink": mavlink}
    cfg = loaded.config.can[0]
    assert isinstance(cfg, CanConfig)
    walls: dict[str, list[float]] = {"per_frame": [], "batch": [], "per_frame_blf": [], "batch_blf": []}
    decode: dict[str, list[float]] = {"per_frame": [], "batch": [], "per_frame_blf": [], "batch_blf": []}
    span, frames, states = 0.0, 0, 0
    with tempfile.TemporaryDirectory() as tmp:
        outs = {mode: Path(tmp) / f"{mode}.jsonl" for mode in walls}
        blf = Path(tmp) / "sim.blf"  # the same frames as a BLF log
        writer = can_lib.BLFWriter(str(blf))
        for msg in read_candump(can, lambda reason, detail: None):
            writer.on_message_received(msg)
        writer.stop()
        readers: list[tuple[str, Any, Path]] = [
            ("per_frame", CanReplay, can),
            ("batch", BatchCanReplay, can),
            ("per_frame_blf", CanReplay, blf),
            ("batch_blf", BatchLogReplay, blf),
        ]
        for _ in range(repeats):
            for mode, out in outs.items():
                logs = {**files, "can": blf} if mode.endswith("_blf") else files
                result = replay(loaded, logs, progress=False, out=out, batch=mode.startswith("batch"))
                walls[mode].append(result.wall_s)
                if mode == "per_frame":
                    span, states = result.log_span_s, result.pipeline.states
            for mode, cls, path in readers:
                t0 = time.perf_counter()
                src = cls(path, cfg, mapped_only=cfg.bus.kernel_filters)
                for _ in src:
                    pass
                decode[mode].append(time.perf_counter() - t0)
                decoder = src.decoder
                assert isinstance(decoder, CanDecoder)
                frames = decoder.frames + src.filtered_frames + src.skipped_frames
        identical = {
            "batch": outs["batch"].read_bytes() == outs["per_frame"].read_bytes(),
            "batch_blf": outs["batch_blf"].read_bytes() == outs["per_frame_blf"].read_bytes(),
        }
    wall = {mode: statistics.median(w) for mode, w in walls.items()}
    dec = {mode: statistics.median(d) for mode, d in decode.items()}
    return {
        "with_out": {
            "states": states,
            "per_frame_wall_s": round(wall["per_frame"], 3),
            "batch_wall_s": round(wall["batch"], 3),
            "per_frame_x_real_time": round(span / wall["per_frame"], 2),
            "batch_x_real_time": round(span / wall["batch"], 2),
            "batch_over_per_frame": round(wall["per_frame"] / wall["batch"], 2),
            "per_frame_blf_x_real_time": round(span / wall["per_frame_blf"], 2),
            "batch_blf_x_real_time": round(span / wall["batch_blf"], 2),
            "states_identical": identical["batch"],
            "blf_states_identical": identical["batch_blf"],
            "all_s": {mode: [round(w, 3) for w in ws] for mode, ws in walls.items()},
        },
        "can_read_decode": {
            "frames": frames,
            "per_frame_frames_per_s": round(frames / dec["per_frame"]),
            "batch_frames_per_s": round(frames / dec["batch"]),
            "batch_over_per_frame": round(dec["per_frame"] / dec["batch"], 2),
            "blf_per_frame_frames_per_s": round(frames / dec["per_frame_blf"]),
            "blf_batch_frames_per_s": round(frames / dec["batch_blf"]),
            "blf_batch_over_per_frame": round(dec["per_frame_blf"] / dec["batch_blf"], 2),
        },
    }


def batch_split(can: Path, mavlink: Path, *, repeats: int) -> dict[str, Any]:
    """Where the batch replay's time goes, per epoch, in CPU time (``time.process_time``: less sensitive to a
    loaded machine than wall time), each piece measured alone on the same data, medians of ``repeats``: each
    source read and decoded by its batch reader, the merge by runs, the estimator on the runs as the pipeline feeds
    it (``Estimator.step_run``: whole epochs by blocks), the pipeline with the estimator's outputs played back
    (merger, counters, the replay's per-state count) and the ``--out`` writer on the states."""
    from collections import Counter

    from alphanav.tools.daemon.config import builtin, sources
    from alphanav.tools.daemon.output import StatesFile
    from alphanav.tools.daemon.pipeline import Pipeline
    from alphanav.tools.daemon.sources import open_replay
    from alphanav.tools.replay import arrival_runs, default_config

    loaded = builtin(default_config(can=True, mavlink=True))
    files = {"can": can, "mavlink": mavlink}
    infos = sources(loaded.config)
    clock = time.process_time
    cpu: dict[str, list[float]] = {}
    epochs = 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            decode = 0.0
            for info in infos:
                t0 = clock()
                src = open_replay(info, files[info.name], batch=True)
                while not src.ended:
                    src.poll(0.0)
                src.close()
                decode += clock() - t0
                cpu.setdefault(f"read_decode_{info.name}", []).append(clock() - t0)
            srcs = [open_replay(info, files[info.name], batch=True) for info in infos]
            t0 = clock()
            runs = list(arrival_runs(srcs))
            cpu.setdefault("merge_by_runs", []).append(max(0.0, clock() - t0 - decode))
            est = Estimator(loaded.config.estimator)
            t0 = clock()
            by_run = [est.step_run(run) for _, run in runs]  # as the pipeline feeds it (whole epochs by blocks)
            cpu.setdefault("estimator", []).append(clock() - t0)
            outputs: list[Any] = []
            for (_, run), got in zip(runs, by_run, strict=True):
                part: list[Any] = [None] * len(run)
                for k, state in got:
                    part[k] = state
                outputs += part
            states = [o for o in outputs if o is not None]
            epochs = len(states)
            by_health: Counter[int] = Counter()

            def emit(state: Any, t_receive: float, counts: Counter[int] = by_health) -> None:
                counts[state.health] += 1

            played = Estimator(loaded.config.estimator)
            recorded = iter(outputs)
            played.step = lambda sample, _next=recorded.__next__: _next()  # type: ignore[method-assign,misc]
            pipe = Pipeline.for_config(loaded.config, played, emit)
            t0 = clock()
            for index, run in runs:
                pipe.feed_replay(index, run)
            pipe.flush()
            cpu.setdefault("pipeline", []).append(clock() - t0)
            t0 = clock()
            with StatesFile(Path(tmp) / "states.jsonl") as out:
                for state in states:
                    out.write(state)
            cpu.setdefault("out_writer", []).append(clock() - t0)
    per_epoch = {k: round(statistics.median(v) / max(1, epochs) * 1e6, 2) for k, v in cpu.items()}
    total = sum(per_epoch.values())
    return {
        "epochs": epochs,
        "cpu_us_per_epoch": per_epoch,
        "cpu_us_per_epoch_total": round(total, 2),
        "cpu_x_real_time": round(1000.0 / total, 2) if total else None,  # an epoch per ms of log (1 kHz)
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m alphanav.tools.bench.replay_speed", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--duration-s", type=float, default=30.0, help="length of the simulated log, s")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--can", type=Path, help="a CAN log instead of the simulated one")
    parser.add_argument("--mavlink", type=Path, help="a tlog instead of the simulated one")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        if args.can and args.mavlink:
            can, mav = args.can, args.mavlink
        else:
            can, mav = simulated_logs(args.duration_s, Path(tmp))
        result = bench(can, mav, repeats=args.repeats)
        result.update(batch_vs_per_frame(can, mav, repeats=args.repeats))
        result["batch_split"] = batch_split(can, mav, repeats=args.repeats)
    result["load_avg_1min_before"] = load_before
    result["load_avg_1min_after"] = os.getloadavg()[0]
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
