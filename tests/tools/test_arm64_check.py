"""The arm64 stage's comparison of two replays and the tools' cache directory (the stage itself runs in CI)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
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


_STALE_MOUNTS_SCRIPT = """
import os, subprocess, sys
from pathlib import Path
from alphanav.tools.arm64_check import clear_stale_mounts
root = Path(sys.argv[1])
for name in ("proc", "sys", "dev"):
    (root / name).mkdir(parents=True)
for name in ("proc", "sys"):  # what a killed run leaves: the third is a plain directory
    subprocess.run(["mount", "-t", "tmpfs", "stale", str(root / name)], check=True)
print(sorted(p.name for p in clear_stale_mounts(root)), [os.path.ismount(root / n) for n in ("proc", "sys", "dev")])
"""


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("unshare") is None, reason="needs root and unshare")
def test_mounts_a_killed_run_left_in_the_root_are_cleared(tmp_path: Path) -> None:
    # In a mount namespace of its own, as the check runs, so that nothing here can touch the host's mounts.
    script = [sys.executable, "-c", _STALE_MOUNTS_SCRIPT, str(tmp_path / "root")]
    cmd = ["unshare", "--mount", "--propagation", "private", *script]
    done = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "['proc', 'sys'] [False, False, False]"
