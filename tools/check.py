"""The whole test suite, as CI runs it: lint, types, the import contract, pytest, the vcan tests, the arm64 stage.

``python -m alphanav.tools.check [--quick] [--no-arm64] [--burners N] [--repeat N] [PYTEST ARGS]``
(``tools/bootstrap.sh test`` passes its arguments here). Stops at the first failing stage and exits with its status.

- pytest runs on every core (pytest-xdist ``-n auto --dist loadfile``: a file's tests share one worker, so its
  module fixtures are computed once); PYTEST ARGS are added to it (``-n 0`` runs it in one process).
- ``--quick``: the edit-test loop (under 90 s): the same lint, type and contract stages, then the tests not marked
  ``slow`` (``-m "not vcan and not slow"``), and no vcan stage. ``slow`` marks the tests of more than a few
  seconds (long simulations, Monte Carlo runs, whole-daemon processes); CI runs everything.
- The tests marked vcan need a real vcan0: they run directly where this kernel has CAN, else inside the VM of
  :mod:`tools.vcan_vm`. That stage runs beside pytest, not after it (the two are independent: the guest has its
  own loopback, /dev/shm and TMPDIR): on 2 cores the VM's emulated CPU fills what pytest's workers leave idle,
  which took the two from 238 + 159 s in a row to about their longer one. Its output is kept and printed whole
  when it ends, so that it does not interleave with pytest's.
- Last, the aarch64 stage (:mod:`tools.arm64_check`): alphanav installed and run in an emulated Debian arm64
  root (``--no-arm64`` leaves it out of a local run; CI runs it).
- ``--burners N``: N processes that burn a CPU each run beside the suite (the loaded CI machine, on purpose);
  ``--repeat N``: the suite N times in a row, stopping at the first failure. ``tools/stress_check.sh`` is
  ``--burners 2 --repeat 3``: the proof that no test depends on the machine's speed.

See docs/testing.md.
"""

from __future__ import annotations

import multiprocessing
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def _stage(name: str, cmd: list[str], env: dict[str, str] | None = None) -> int:
    print(f"== {name}: {' '.join(cmd)}", flush=True)
    t0 = time.monotonic()
    rc = subprocess.call(cmd, cwd=ROOT, env=None if env is None else {**os.environ, **env})
    _report(name, rc, time.monotonic() - t0)
    return rc


def _report(name: str, rc: int, seconds: float) -> None:
    print(f"== {name}: {'ok' if rc == 0 else f'FAILED ({rc})'} in {seconds:.1f} s", flush=True)


class _BackgroundStage:
    """A stage run beside the others, its output kept in a file and printed whole by :meth:`wait`."""

    def __init__(self, name: str, cmd: list[str], env: dict[str, str]) -> None:
        self.name = name
        print(f"== {name} (beside the next stages, output when it ends): {' '.join(cmd)}", flush=True)
        self._out = tempfile.TemporaryFile(mode="w+b")  # noqa: SIM115 (outlives this call: closed by wait())
        self._t0 = time.monotonic()
        self._proc = subprocess.Popen(
            cmd, cwd=ROOT, env={**os.environ, **env}, stdout=self._out, stderr=subprocess.STDOUT
        )

    def wait(self) -> int:
        rc = self._proc.wait()
        seconds = time.monotonic() - self._t0
        self._out.seek(0)
        print(f"== {self.name}: its output", flush=True)
        sys.stdout.buffer.write(self._out.read())
        sys.stdout.flush()
        self._out.close()
        _report(self.name, rc, seconds)
        return rc


def kernel_has_can() -> bool:
    """True when this kernel can open a SocketCAN raw socket (AF_CAN)."""
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except (OSError, AttributeError):
        return False
    return True


#: Where the tests marked vcan live (tests/tools/test_check_stages.py checks that no vcan test is elsewhere).
VCAN_TESTS = "tests/integration/test_*_vcan.py"


def vcan_test_files() -> list[str]:
    """The vcan tests' files, relative to the repository: only these are collected in the VM (collecting the whole
    integration folder imported every module there, under emulation: about 30 s of the stage's 220 s)."""
    return sorted(str(path.relative_to(ROOT)) for path in ROOT.glob(VCAN_TESTS))


def _vcan_stage() -> tuple[str, list[str]]:
    """The tests marked vcan: directly where this kernel has CAN, else in the VM."""
    pytest = [sys.executable, "-m", "pytest", "-m", "vcan", "-q", "--color=no", "-p", "no:cacheprovider"]
    pytest += ["-p", "no:hypothesispytest", *vcan_test_files()]  # under emulation every import costs seconds
    if kernel_has_can():
        return "vcan", pytest
    return "vcan (VM)", [sys.executable, "-m", "alphanav.tools.vcan_vm", "--timeout", "900", "--", *pytest]


def _burn() -> None:  # pragma: no cover (a burner process)
    while True:
        pass


def run_suite(pytest_args: list[str], *, quick: bool, arm64: bool = True) -> int:
    """The stages once; the status of the first that failed (0: all passed)."""
    marks = "not vcan and not slow" if quick else "not vcan"
    checks: list[tuple[str, list[str]]] = [
        ("ruff", [str(BIN / "ruff"), "check", "."]),
        ("ruff format", [str(BIN / "ruff"), "format", "--check", "."]),
        ("mypy", [str(BIN / "mypy")]),
        ("import contract", [str(BIN / "lint-imports")]),
        ("dead code", [str(BIN / "vulture")]),  # [tool.vulture] in pyproject.toml; tools/dead_code_whitelist.py
    ]
    for name, cmd in checks:
        rc = _stage(name, cmd)
        if rc != 0:
            return rc
    vcan = None
    if not quick:
        name, cmd = _vcan_stage()
        vcan = _BackgroundStage(name, cmd, env={"ALPHANAV_REQUIRE_VCAN": "1"})  # no silent skip without vcan0
    pytest = [sys.executable, "-m", "pytest", "-m", marks, "-n", "auto", "--dist", "loadfile", *pytest_args]
    rc = _stage("pytest", pytest)
    if vcan is not None:
        vcan_rc = vcan.wait()  # waited for and reported whatever pytest gave
        rc = rc or vcan_rc
    if rc != 0 or quick or not arm64:
        return rc
    return _stage("arm64 (emulated)", [sys.executable, "-m", "alphanav.tools.arm64_check"])


def _take(argv: list[str], flag: str) -> int | None:
    """The integer value of ``flag N`` in ``argv`` (removed from it), None when absent."""
    if flag not in argv:
        return None
    i = argv.index(flag)
    try:
        value = int(argv[i + 1])
    except (IndexError, ValueError):
        raise SystemExit(f"{flag} needs a whole number") from None
    del argv[i : i + 2]
    return value


def main(argv: list[str]) -> int:
    argv = list(argv)
    quick = "--quick" in argv
    if quick:
        argv.remove("--quick")
    arm64 = "--no-arm64" not in argv
    if not arm64:
        argv.remove("--no-arm64")
    burners = _take(argv, "--burners") or 0
    repeat = _take(argv, "--repeat") or 1
    procs = [multiprocessing.Process(target=_burn, daemon=True) for _ in range(burners)]
    for p in procs:
        p.start()
    if procs:
        print(f"== {burners} CPU burner(s) running: pids {', '.join(str(p.pid) for p in procs)}", flush=True)
    t0 = time.monotonic()
    try:
        for n in range(1, repeat + 1):
            if repeat > 1:
                print(f"== run {n} of {repeat} ({time.strftime('%H:%M:%S')})", flush=True)
            t_run = time.monotonic()
            rc = run_suite(argv, quick=quick, arm64=arm64)
            if repeat > 1:
                print(f"== run {n} of {repeat}: {'passed' if rc == 0 else f'FAILED ({rc})'} "
                      f"in {time.monotonic() - t_run:.1f} s", flush=True)  # fmt: skip
            if rc != 0:
                return rc
    finally:
        for p in procs:
            p.terminate()
            p.join(5)
    if repeat > 1:
        print(f"== all {repeat} runs passed in {time.monotonic() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
