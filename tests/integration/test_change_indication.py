"""The replay change indicator (tools/bench/change_indication.py): the committed CSV is what ``alphanav replay`` gives
on the committed log. A failure here means the numbers changed: if on purpose, regenerate the file with
``python -m alphanav.tools.bench.change_indication --write`` and commit it with the reason."""

from __future__ import annotations

from pathlib import Path

import pytest

from alphanav.estimator.kernel import ENV_VAR, load
from alphanav.tools.bench.change_indication import COLUMNS, differences, paths, replay_csv

# The committed file is the numpy reference's, bit for bit; the compiled kernel's states differ from it by rounding
# only (1e-14 relative), far below the file's stated precision, so the same file holds for both paths.
_BACKENDS = ["numpy"] + (["c"] if load("auto")[0] is not None else [])


@pytest.mark.parametrize("backend", _BACKENDS)
def test_the_replay_gives_the_committed_states(backend: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV_VAR, backend)
    can_log, tlog, csv = paths()
    diff = differences(csv.read_text(), replay_csv(can_log, tlog))
    assert not diff, (
        "alphanav replay's states differ from the committed change indication "
        f"{csv.name}:\n  "
        + "\n  ".join(diff)
        + "\nif intended: python -m alphanav.tools.bench.change_indication --write"
    )


def test_the_batch_replay_gives_the_committed_states(tmp_path: Path) -> None:
    """``--batch`` on the committed BLF, and on its frames written as a candump .log."""
    import can

    from alphanav.drivers.can.logfiles import read_blf

    blf, tlog, csv = paths()
    log = tmp_path / "car_figure8.log"
    writer = can.CanutilsLogWriter(str(log), channel="can0")
    for msg in read_blf(blf, lambda reason, detail: pytest.fail(detail)):
        writer.on_message_received(msg)
    writer.stop()
    for can_log in (log, blf):  # candump by blocks of lines; BLF by blocks of the reader's frames
        diff = differences(csv.read_text(), replay_csv(can_log, tlog, batch=True))
        assert not diff, (
            f"alphanav replay --batch on {can_log.name} differs from the committed change indication:\n  "
            + "\n  ".join(diff)
        )


def test_a_change_is_reported_by_column_and_rounding_steps() -> None:
    text = paths()[2].read_text()
    rows = [line.split(",") for line in text.splitlines()]
    assert len(rows) > 200 and all(len(r) == len(COLUMNS) for r in rows)
    height = [name for name, _, _ in COLUMNS].index("height_m")
    changed = [list(r) for r in rows]
    changed[100][height] = f"{float(rows[100][height]) + 0.0003:.4f}"  # 0.3 mm
    diff = differences(text, "\n".join(",".join(r) for r in changed) + "\n")
    assert diff == [
        f"first changed row: seq {rows[100][0]} (row 100)",
        "height_m: 1 value(s) changed, by up to 3 rounding step(s)",
    ]
    assert differences(text, text) == []
