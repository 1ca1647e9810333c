"""Writes a whole run to files, chunk by chunk: CAN logs, tlog, truth CSV and metadata JSON.

The file names are ``<stem>.log``, ``.asc``, ``.blf`` (CAN), ``<stem>.tlog`` (MAVLink), ``<stem>_truth.csv`` and
``<stem>_meta.json``; on request (formats ``dronecan`` and ``dronecan-blf``, not in the default set: the library's
serialization is slow) ``<stem>_dronecan.log`` and ``<stem>_dronecan.blf``, the same IMU and GPS as DroneCAN nodes
in a candump and a Vector BLF log (:mod:`.dronecan_out`).
The same seed and configuration give byte-identical files.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import can

from .can_out import CAN_LOG_FORMATS, CanEncoder, open_can_log
from .mavlink_out import MavlinkEncoder, TlogWriter
from .simulate import SimResult, Simulator
from .timeline import EPOCH_S, Reorderer, Timed
from .truth_file import TruthWriter, write_metadata

#: The output formats ``write_run`` writes by default.
FORMATS = (*CAN_LOG_FORMATS, "tlog")
#: Formats written only when asked for.
EXTRA_FORMATS = ("dronecan", "dronecan-blf")
#: The DroneCAN formats and the suffix of their file.
_DRONECAN_FORMATS = {"dronecan": "log", "dronecan-blf": "blf"}


def write_run(
    sim: Simulator,
    out_dir: Path,
    *,
    formats: Sequence[str] = FORMATS,
    stem: str = "sim",
    chunk_s: float = 10.0,
    can_encoder: CanEncoder | None = None,
    mavlink_encoder: MavlinkEncoder | None = None,
    on_chunk: Callable[[SimResult], None] | None = None,
) -> list[Path]:
    """Run ``sim`` to its end and write its files into ``out_dir`` (created); returns the paths written.

    ``on_chunk`` is called after each chunk (a progress bar).
    """
    unknown = sorted(set(formats) - set(FORMATS) - set(EXTRA_FORMATS))
    if unknown:
        known = ", ".join((*FORMATS, *EXTRA_FORMATS))
        raise ValueError(f"unknown output format(s) {', '.join(unknown)}; known: {known}")
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    can_writers: list[can.io.generic.MessageWriter] = []
    for fmt in CAN_LOG_FORMATS:
        if fmt in formats:
            p = out_dir / f"{stem}.{fmt}"
            can_writers.append(open_can_log(p, epoch_s=EPOCH_S))
            paths.append(p)
    dronecan_writers: list[can.io.generic.MessageWriter] = []
    dronecan_enc = None
    dronecan_order: Reorderer[can.Message] = Reorderer()
    for fmt, suffix in _DRONECAN_FORMATS.items():
        if fmt in formats:
            from .dronecan_out import DroneCanEncoder

            p = out_dir / f"{stem}_dronecan.{suffix}"
            dronecan_writers.append(open_can_log(p, epoch_s=EPOCH_S))
            dronecan_enc = dronecan_enc or DroneCanEncoder(epoch_s=EPOCH_S)
            paths.append(p)
    tlog = None
    if "tlog" in formats:
        tlog = TlogWriter(out_dir / f"{stem}.tlog", epoch_s=EPOCH_S)
        paths.append(out_dir / f"{stem}.tlog")
    truth_path = out_dir / f"{stem}_truth.csv"
    truth = TruthWriter(truth_path)
    paths.append(truth_path)
    can_enc = can_encoder or CanEncoder() if can_writers else None
    mav_enc = mavlink_encoder or MavlinkEncoder() if tlog else None
    can_order: Reorderer[can.Message] = Reorderer()
    mav_order: Reorderer[bytes] = Reorderer()
    last: SimResult | None = None

    def to_can_logs(items: Iterable[Timed[can.Message]]) -> None:
        for it in items:
            for w in can_writers:
                w.on_message_received(it.item)

    def to_dronecan(items: Iterable[Timed[can.Message]]) -> None:
        for it in items:
            for w in dronecan_writers:
                w.on_message_received(it.item)

    def to_tlog(items: Iterable[Timed[bytes]]) -> None:
        assert tlog is not None
        for it in items:
            tlog.write(it)

    try:
        for chunk in sim.chunks(chunk_s):
            # nothing later can be sent before the next epoch's sensor time (latencies are >= 0)
            safe = (int(chunk.imu.seq[-1]) + 1) / sim.config.rate_hz
            if can_enc is not None:
                to_can_logs(can_order.push(can_enc.encode(chunk), safe))
            if mav_enc is not None:
                to_tlog(mav_order.push(mav_enc.encode(chunk), safe))
            if dronecan_enc is not None:
                to_dronecan(dronecan_order.push(dronecan_enc.encode(chunk), safe))
            truth.write(chunk)
            last = chunk
            if on_chunk is not None:
                on_chunk(chunk)
        to_can_logs(can_order.flush())
        if dronecan_writers:
            to_dronecan(dronecan_order.flush())
        if tlog is not None:
            to_tlog(mav_order.flush())
    finally:
        for w in can_writers:
            w.stop()
        for w in dronecan_writers:
            w.stop()
        if tlog is not None:
            tlog.close()
        truth.close()
    assert last is not None
    meta = out_dir / f"{stem}_meta.json"
    write_metadata(meta, last, files=[p.name for p in paths])
    paths.append(meta)
    return paths
