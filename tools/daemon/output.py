"""``--out states.jsonl``: every navigation state as one JSON line, with no wall-clock value in it.

Each line is the :class:`estimator.state.NavState` as JSON (msgspec, shortest round-trip floats): ``time`` (s,
the estimator's time base), ``seq``, ``mode``, ``lat``, ``lon`` (rad), ``height`` (m), ``v_eb_n`` (m/s),
``q_nb``, ``omega_ib_b`` (rad/s), ``alpha_ib_b`` (rad/s^2), ``accel_bias_b`` (m/s^2), ``angular_accel_bias_b``
(rad/s^2), ``gyro_bias_b`` (rad/s), ``std`` (18 values, the error-state order of :mod:`estimator.indices`),
``health`` (bits of :class:`estimator.health.Health`), ``test_ratios`` and ``covariance`` (null unless
configured). The same samples give the same file, byte for byte: a replay is compared with another, or with a
live run of the same frames, by comparing files.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import BinaryIO

import msgspec

from alphanav.estimator.state import NavState

#: Bytes of lines gathered before they are written (one write per ~100 states instead of two per state).
_WRITE_BYTES = 1 << 16


class StatesFile:
    """Appends states to a JSON-lines file; :meth:`flush` makes them visible to readers."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self._file: BinaryIO = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._encoder = msgspec.json.Encoder()
        self._lines = bytearray()
        self.written = 0

    def write(self, state: NavState) -> None:
        """One state, one line."""
        lines = self._lines
        self._encoder.encode_into(state, lines, -1)  # appended to the lines not yet written
        lines += b"\n"
        self.written += 1
        if len(lines) >= _WRITE_BYTES:
            self._file.write(lines)
            lines.clear()

    def flush(self) -> None:
        if self._lines:
            self._file.write(self._lines)
            self._lines.clear()
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self.flush()
            self._file.close()

    def __enter__(self) -> StatesFile:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def read_states(path: Path | str) -> list[dict[str, object]]:
    """The states of a file written by :class:`StatesFile`, as dicts (tests and tools)."""
    return [msgspec.json.decode(line) for line in Path(path).read_bytes().splitlines() if line]
