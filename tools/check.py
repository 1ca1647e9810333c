"""The whole test suite, as CI runs it: lint, types, the import contract, then pytest.

``python -m alphanav.tools.check [PYTEST ARGS]``. Stops at the first failing stage and exits with its status.
Stages that need a real vcan0 run inside the VM of :mod:`tools.vcan_vm` when this kernel has no CAN.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def _stage(name: str, cmd: list[str], env: dict[str, str] | None = None) -> int:
    print(f"== {name}: {' '.join(cmd)}", flush=True)
    t0 = time.monotonic()
    rc = subprocess.call(cmd, cwd=ROOT, env=None if env is None else {**os.environ, **env})
    print(f"== {name}: {'ok' if rc == 0 else f'FAILED ({rc})'} in {time.monotonic() - t0:.1f} s", flush=True)
    return rc


def kernel_has_can() -> bool:
    """True when this kernel can open a SocketCAN raw socket (AF_CAN)."""
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except (OSError, AttributeError):
        return False
    return True


def _vcan_stage() -> tuple[str, list[str]]:
    """The tests marked vcan (in tests/integration): directly where this kernel has CAN, else in the VM."""
    pytest = [sys.executable, "-m", "pytest", "-m", "vcan", "-q", "--color=no", "-p", "no:cacheprovider"]
    pytest += ["-p", "no:hypothesispytest", "tests/integration"]  # under emulation every import costs seconds
    if kernel_has_can():
        return "vcan", pytest
    return "vcan (VM)", [sys.executable, "-m", "alphanav.tools.vcan_vm", "--timeout", "900", "--", *pytest]


def main(argv: list[str]) -> int:
    stages: list[tuple[str, list[str]]] = [
        ("ruff", [str(BIN / "ruff"), "check", "."]),
        ("ruff format", [str(BIN / "ruff"), "format", "--check", "."]),
        ("mypy", [str(BIN / "mypy")]),
        ("import contract", [str(BIN / "lint-imports")]),
        ("dead code", [str(BIN / "vulture")]),  # [tool.vulture] in pyproject.toml; tools/dead_code_whitelist.py
        ("pytest", [sys.executable, "-m", "pytest", "-m", "not vcan", *argv]),
    ]
    for name, cmd in stages:
        rc = _stage(name, cmd)
        if rc != 0:
            return rc
    name, cmd = _vcan_stage()
    return _stage(name, cmd, env={"ALPHANAV_REQUIRE_VCAN": "1"})  # no silent skip: fail without vcan0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
