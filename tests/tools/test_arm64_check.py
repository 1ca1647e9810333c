"""The arm64 stage's comparison of two replays and the tools' cache directory (the stage itself runs in CI)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from alphanav.tools.arm64_check import REL_TOL, CheckError, compare_states
from alphanav.tools.cache import cache_dir

STATE = {"seq": 7, "mode": "AAINS", "health": 0, "lat_rad": 0.5614, "v_eb_n": [1.25, -0.5, 0.0], "std": {"p": 0.3}}


def _write(path: Path, states: list[dict[str, object]]) -> Path:
    path.write_text("".join(json.dumps(s) + "\n" for s in states))
    return path


def _with(**changes: object) -> dict[str, object]:
    return {**STATE, **changes}


def test_identical_replays_compare_byte_for_byte(tmp_path: Path) -> None:
    result = compare_states(_write(tmp_path / "a", [STATE, STATE]), _write(tmp_path / "b", [STATE, STATE]))
    assert result["states"] == 2 and result["byte_identical_states"] == 2
    assert result["max_rel_difference"]["rel"] == 0.0


def test_last_bit_differences_are_within_tolerance_and_reported(tmp_path: Path) -> None:
    other = _with(lat_rad=0.5614 * (1 + 1e-13), v_eb_n=[1.25 * (1 + 1e-12), -0.5, 1e-15])
    result = compare_states(_write(tmp_path / "a", [STATE]), _write(tmp_path / "b", [other]))
    assert result["byte_identical_states"] == 0
    worst = result["max_rel_difference"]
    assert worst["field"] == "v_eb_n[0]" and 5e-13 < worst["rel"] < 2e-12 and worst["seq"] == 7
    assert result["max_abs_difference"]["field"] == "v_eb_n[0]"  # 1.25e-12 beats lat's 5.6e-14 and 1e-15


@pytest.mark.parametrize(
    ("other", "message"),
    [
        (_with(lat_rad=0.5614 * (1 + 10 * REL_TOL)), "lat_rad"),
        (_with(health=256), "health is 0 on the host and 256"),
        (_with(mode="TINS"), "mode is 'AAINS'"),
        (_with(v_eb_n=[1.25, -0.5]), "v_eb_n"),
        ({k: v for k, v in STATE.items() if k != "std"}, "has keys"),
        (_with(std={"p": float("nan")}), "std.p"),
    ],
    ids=["float-beyond-tolerance", "health", "mode", "shorter-list", "missing-key", "nan-vs-number"],
)
def test_a_real_difference_fails_with_the_field_named(tmp_path: Path, other: dict[str, object], message: str) -> None:
    with pytest.raises(CheckError, match="seq 7") as err:
        compare_states(_write(tmp_path / "a", [STATE]), _write(tmp_path / "b", [other]))
    assert message in str(err.value)


def test_a_different_number_of_states_fails(tmp_path: Path) -> None:
    with pytest.raises(CheckError, match="2 states, the arm64 replay 1"):
        compare_states(_write(tmp_path / "a", [STATE, STATE]), _write(tmp_path / "b", [STATE]))


def test_the_cache_directory_follows_option_then_environment_then_xdg(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("ALPHANAV_CACHE_DIR", raising=False)
    assert cache_dir() == (tmp_path / "xdg" / "alphanav").resolve()
    monkeypatch.setenv("ALPHANAV_CACHE_DIR", str(tmp_path / "env"))
    assert cache_dir() == (tmp_path / "env").resolve()
    assert cache_dir(tmp_path / "opt") == (tmp_path / "opt").resolve()
