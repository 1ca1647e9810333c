"""``python -m alphanav.tools.arm64_check``: install and run alphanav on aarch64 Linux, emulated, as a test stage.

The daemon's first home is an aarch64 companion computer (Raspberry Pi 4/5, Jetson Orin, i.MX 8). This check
builds (once) a Debian bookworm arm64 root (glibc 2.36, Python 3.11) with ``mmdebstrap``, runs it under
qemu-user emulation (``qemu-user-static`` through ``binfmt_misc``; exact for function, slow for speed), installs
alphanav there into a virtual environment from the repository's files and the package registry's aarch64 wheels
(the README's install step, with the pinned versions), and inside that root runs:

1. ``alphanav --version``;
2. ``alphanav check-config`` on every shipped example configuration;
3. ``alphanav replay`` of the replay change indicator's committed log (``tests/integration/change_indication``),
   compared state by state with the same replay on this (x86_64) machine: the same states, sequence numbers,
   modes and health flags, and every number within ``REL_TOL`` relative (or ``ABS_TOL``) of the host's;
4. the compiled estimator kernel (built at install time with the root's gcc) loads (``check-config``'s path for
   each example is recorded too);
5. the built-in demo, with ``alphanav echo`` in the same root receiving ``DEMO_STATES`` of its states over Zenoh.

Why a tolerance and not bytes: replay is bit-identical on one machine and build. The compiled kernel is built with
``-ffp-contract=off`` on both architectures, so the compiler fuses no multiply-adds of its own; but the libm
(``sin``, ``cos``, ``sqrt`` are exact, the others not) and the OpenBLAS kernels of the two numpy wheels round
differently in the last bits (aarch64's use fused multiply-adds), so states agree to about 1e-12 relative, not bit
for bit. The check prints the largest difference it saw.

The root and pip's download cache are kept in ``arm64/`` under the cache directory (``--cache-dir``,
``$ALPHANAV_CACHE_DIR`` or ``~/.cache/alphanav``), so a later run on the same machine only reinstalls alphanav.
The mounts it makes inside the root live in a private mount namespace of their own (the check runs itself again
under ``unshare --mount``), so they vanish with the check's process however it ends, and a run killed half-way
leaves nothing mounted for the next; a lock on the cache makes a second check on the same machine wait for the
first (both would install into the same root).
Needs root (chroot, mounts, binfmt registration) and the Debian packages ``qemu-user-static`` and ``mmdebstrap``,
which it installs with apt when missing. The host kernel needs no CAN: this check is about the package and the
pipeline; the SocketCAN path has its own stage (``tools/vcan_vm.py``).
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import math
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from alphanav.tools.cache import ENV, cache_dir

ROOT = Path(__file__).resolve().parent.parent
SUITE, MIRROR = "bookworm", "http://deb.debian.org/debian"
#: Debian packages of the root (a new list builds a new root: the list is part of its marker).
ROOT_PACKAGES = ("python3", "python3-venv", "python3-pip", "ca-certificates")
#: What building the compiled estimator kernel at install time needs (as on a board: without these the install
#: still works and the numpy path runs); added to an existing root when missing.
BUILD_PACKAGES = ("gcc", "libc6-dev", "python3-dev")
ROOT_VERSION = "1"
BINFMT_CONF = Path("/usr/lib/binfmt.d/qemu-aarch64.conf")
BINFMT_DIR = Path("/proc/sys/fs/binfmt_misc")
HOST_PACKAGES = {"qemu-user-static": "/usr/bin/qemu-aarch64-static", "mmdebstrap": "/usr/bin/mmdebstrap"}
#: Where the venv lives inside the root: the path the README's install step and the systemd unit use.
VENV = "/opt/alphanav"
SRC = "/usr/src/alphanav"
CHANGE_LOG = ROOT / "tests" / "integration" / "change_indication"
#: A number of the arm64 replay agrees with the host's to REL_TOL relative or ABS_TOL absolute (see above).
REL_TOL, ABS_TOL = 1e-9, 1e-12
#: The demo's states the subscriber must receive, and the bound on each wait for the demo (s).
DEMO_STATES, DEMO_WAIT_S = 50, 300
HOST_CA, HOST_CA_IN_ROOT = "/etc/ssl/certs/ca-certificates.crt", "/etc/ssl/certs/host-ca-certificates.crt"
#: Found before the environment is replaced by the root's (chroot lives in the host's /usr/sbin).
CHROOT = shutil.which("chroot") or "/usr/sbin/chroot"
#: Set in the environment of the check's run inside its own mount namespace (see ``in_private_mounts``).
NAMESPACE_ENV = "ALPHANAV_ARM64_PRIVATE_MOUNTS"


class CheckError(Exception):
    """A step of the check failed; the message says which and why."""


def _log(text: str) -> None:
    print(f"arm64-check: {text}", file=sys.stderr, flush=True)


def _run(cmd: Sequence[str], *, timeout_s: float | None = None, **kwargs: Any) -> subprocess.CompletedProcess[str]:
    try:
        done = subprocess.run(list(cmd), capture_output=True, text=True, check=False, timeout=timeout_s, **kwargs)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CheckError(f"{shlex.join(cmd)}: {exc}") from exc
    if done.returncode != 0:
        tail = (done.stderr.strip() or done.stdout.strip())[-3000:]
        raise CheckError(f"{shlex.join(cmd)} exited {done.returncode}:\n{tail}")
    return done


def ensure_host() -> None:
    """The Debian packages, ``binfmt_misc`` mounted and qemu's aarch64 interpreter registered."""
    if os.geteuid() != 0:
        raise CheckError("needs root (chroot, mounts, binfmt_misc registration)")
    missing = [pkg for pkg, path in HOST_PACKAGES.items() if not Path(path).exists()]
    if missing:
        _log(f"installing {' '.join(missing)}")
        _run(["apt-get", "update", "-q"])
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        _run(["apt-get", "install", "-y", "-q", "--no-install-recommends", *missing], env=env)
    if not (BINFMT_DIR / "register").exists():
        _run(["mount", "-t", "binfmt_misc", "binfmt_misc", str(BINFMT_DIR)])
    if not (BINFMT_DIR / "qemu-aarch64").exists():
        # The F flag (in Debian's file) opens the interpreter now, so that it also works inside the chroot.
        (BINFMT_DIR / "register").write_text(BINFMT_CONF.read_text().strip() + "\n")
    if "enabled" not in (BINFMT_DIR / "qemu-aarch64").read_text():
        raise CheckError(f"{BINFMT_DIR / 'qemu-aarch64'} is registered but disabled")


def ensure_root(cache: Path) -> tuple[Path, float]:
    """The arm64 root (built once); returns it and the seconds this call spent building it (0 when cached)."""
    root = cache / f"{SUITE}-root"
    marker = root / ".alphanav-root"
    want = f"{ROOT_VERSION} {SUITE} {' '.join(ROOT_PACKAGES)}\n"
    if marker.exists() and marker.read_text() == want:
        return root, 0.0
    shutil.rmtree(root, ignore_errors=True)
    partial = cache / f"{SUITE}-root.partial"
    shutil.rmtree(partial, ignore_errors=True)
    _log(f"building the {SUITE} arm64 root with mmdebstrap (once; several minutes under emulation)")
    t0 = time.monotonic()
    cmd = ["mmdebstrap", "--arch=arm64", "--variant=apt", f"--include={','.join(ROOT_PACKAGES)}"]
    _run([*cmd, SUITE, str(partial), MIRROR], timeout_s=3600)
    partial.rename(root)
    marker.write_text(want)
    return root, time.monotonic() - t0


def in_private_mounts(argv: Sequence[str]) -> int | None:
    """Run this check again in a mount namespace of its own, so that its mounts cannot outlive it.

    Returns the exit status of that run, or None when this process already is it (or ``unshare`` is missing:
    then the mounts are made here, and cleared by ``mounted`` before the next run's)."""
    unshare = shutil.which("unshare")
    if os.environ.get(NAMESPACE_ENV) or unshare is None or os.geteuid() != 0:
        return None
    cmd = [unshare, "--mount", "--propagation", "private", sys.executable, "-m", __spec__.name, *argv]
    return subprocess.run(cmd, env={**os.environ, NAMESPACE_ENV: "1"}, check=False).returncode


@contextlib.contextmanager
def exclusive(cache: Path) -> Iterator[None]:
    """One check at a time per cache: two would install into the same root and mount over each other."""
    with (cache / "lock").open("w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            _log(f"waiting for the arm64 check already running on {cache}")
            fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def clear_stale_mounts(root: Path) -> list[Path]:
    """Unmount what a killed earlier run (one without a namespace of its own) left inside the root; returns it.

    Called with the cache's lock held, so any mount found there belongs to no running check."""
    stale = [root / name for name in ("proc", "sys", "dev") if os.path.ismount(root / name)]
    for target in stale:
        _run(["umount", "-R", "-l", str(target)])
    if stale:
        _log(f"unmounted what an earlier run left mounted: {', '.join(str(path) for path in stale)}")
    return stale


@contextlib.contextmanager
def mounted(root: Path) -> Iterator[None]:
    """/proc, /sys, /dev (and /dev/shm for Zenoh) of the host inside the root, the host's DNS settings and its
    trust store (the package registry may be reached through a proxy whose certificate only the host trusts)."""
    shutil.copyfile("/etc/resolv.conf", root / "etc" / "resolv.conf")
    shutil.copyfile(HOST_CA, root / HOST_CA_IN_ROOT.lstrip("/"))
    clear_stale_mounts(root)
    done: list[Path] = []
    try:
        for name, args in (
            ("proc", ["-t", "proc", "proc"]),
            ("sys", ["-t", "sysfs", "sys"]),
            ("dev", ["--rbind", "/dev"]),
        ):
            target = root / name
            target.mkdir(exist_ok=True)
            _run(["mount", *args, str(target)])
            done.append(target)
        yield
    finally:
        for target in reversed(done):
            subprocess.run(["umount", "-R", "-l", str(target)], check=False, capture_output=True)


def chroot(root: Path, script: str, *, timeout_s: float) -> str:
    """Run a shell script inside the root with a clean environment; returns its stdout."""
    env = {"PATH": f"{VENV}/bin:/usr/local/bin:/usr/bin:/bin", "HOME": "/root", "LANG": "C.UTF-8"}
    env |= {"PIP_CERT": HOST_CA_IN_ROOT, "SSL_CERT_FILE": HOST_CA_IN_ROOT}
    done = _run([CHROOT, str(root), "/bin/sh", "-ec", script], timeout_s=timeout_s, env=env)
    return done.stdout


def ensure_build_packages(root: Path) -> float:
    """The C compiler and Python headers inside the root (apt-get there, once); returns the seconds spent."""
    if (root / "usr/bin/gcc").exists() and (root / "usr/include/python3.11/Python.h").exists():
        return 0.0
    _log(f"installing {' '.join(BUILD_PACKAGES)} in the root (once)")
    t0 = time.monotonic()
    chroot(
        root,
        "export DEBIAN_FRONTEND=noninteractive\napt-get update -q\n"
        f"apt-get install -y -q --no-install-recommends {' '.join(BUILD_PACKAGES)}",
        timeout_s=3600,
    )
    return time.monotonic() - t0


def copy_source(root: Path) -> None:
    """The repository's tracked files (as they are in the work tree) into the root at SRC."""
    dest = root / SRC.lstrip("/")
    shutil.rmtree(dest, ignore_errors=True)
    dest.mkdir(parents=True)
    files = _run(["git", "ls-files", "-z"], cwd=ROOT).stdout.split("\0")
    for name in filter(None, files):
        src = ROOT / name
        if src.is_symlink():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            (dest / name).symlink_to(os.readlink(src))
        elif src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def install(root: Path) -> float:
    """alphanav into VENV inside the root, as the README's install step does; returns the seconds it took."""
    t0 = time.monotonic()
    chroot(
        root,
        f"""
        [ -x {VENV}/bin/python ] || python3 -m venv {VENV}
        {VENV}/bin/pip install --quiet --disable-pip-version-check -c {SRC}/tools/constraints.txt {SRC}
        """,
        timeout_s=3600,
    )
    return time.monotonic() - t0


def compare_states(host: Path, arm: Path) -> dict[str, Any]:
    """Every state of the two replays: the same keys and exact values except floats, which agree to tolerance."""
    a, b = host.read_text().splitlines(), arm.read_text().splitlines()
    if len(a) != len(b):
        raise CheckError(f"the host replay gave {len(a)} states, the arm64 replay {len(b)}")
    worst: dict[str, Any] = {"rel": 0.0, "field": "", "seq": -1}
    worst_abs: dict[str, Any] = {"abs": 0.0, "field": "", "seq": -1}
    identical = 0

    def walk(x: Any, y: Any, path: str, seq: int) -> None:
        if isinstance(x, dict) and isinstance(y, dict):
            if x.keys() != y.keys():
                raise CheckError(f"state seq {seq}: {path or 'state'} has keys {sorted(x)} vs {sorted(y)}")
            for key in x:
                walk(x[key], y[key], f"{path}.{key}" if path else key, seq)
        elif isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
            for i, (u, v) in enumerate(zip(x, y, strict=True)):
                walk(u, v, f"{path}[{i}]", seq)
        elif isinstance(x, float) and isinstance(y, float | int) and not isinstance(y, bool):
            if x == y or (math.isnan(x) and math.isnan(y)):
                return
            if not (math.isfinite(x) and math.isfinite(y)):
                raise CheckError(f"state seq {seq}: {path} is {x!r} on the host and {y!r} on arm64")
            diff, scale = abs(x - y), max(abs(x), abs(y))
            if diff > worst_abs["abs"]:
                worst_abs.update(abs=diff, field=path, seq=seq)
            if scale > ABS_TOL and diff / scale > worst["rel"]:  # below ABS_TOL only the absolute counts
                worst.update(rel=diff / scale, field=path, seq=seq)
            if diff > ABS_TOL and diff > REL_TOL * scale:
                raise CheckError(f"state seq {seq}: {path} is {x!r} on the host and {y!r} on arm64")
        elif x != y:
            raise CheckError(f"state seq {seq}: {path} is {x!r} on the host and {y!r} on arm64")

    for line_a, line_b in zip(a, b, strict=True):
        if line_a == line_b:
            identical += 1
            continue
        sa, sb = json.loads(line_a), json.loads(line_b)
        walk(sa, sb, "", int(sa.get("seq", -1)))
    return {
        "states": len(a),
        "byte_identical_states": identical,
        "max_rel_difference": worst,
        "max_abs_difference": worst_abs,
    }


def replay_args(out: str, log_dir: str) -> list[str]:
    blf, tlog = f"{log_dir}/car_figure8.blf", f"{log_dir}/car_figure8.tlog"
    return ["replay", "--can", blf, "--mavlink", tlog, "--out", out, "--no-progress"]


def run_checks(root: Path) -> dict[str, Any]:
    """Steps 1-4 of the module docstring inside the root; returns the figures."""
    figures: dict[str, Any] = {}
    examples = sorted(p.name for p in (ROOT / "tools" / "examples").glob("*.toml"))
    checks = "\n".join(f"alphanav check-config {SRC}/tools/examples/{name}" for name in examples)
    t0 = time.monotonic()
    out = chroot(root, f"alphanav --version\n{checks}", timeout_s=900)
    figures["version"] = out.splitlines()[0]
    figures["check_config"] = {"examples": examples, "seconds": round(time.monotonic() - t0, 1)}
    # check-config names the path that runs each example's epochs (an example may choose a model the kernel does not
    # implement, which then runs on numpy with that reason); the kernel itself must load here
    figures["estimator_path"] = sorted(
        {line.split("epochs on", 1)[1].strip() for line in out.splitlines() if "epochs on" in line}
    )
    probe = "from alphanav.estimator.kernel import load; _, s = load(); print(s.backend, s.reason)"
    backend = chroot(root, f"python -c {shlex.quote(probe)}", timeout_s=300).strip()
    figures["kernel"] = backend
    if backend.split()[:1] != ["c"]:
        raise CheckError(f"the compiled estimator kernel did not load on aarch64: {backend}")
    _log(f"{figures['version']}; check-config passed on {len(examples)} examples")

    with tempfile.TemporaryDirectory() as tmp:
        host_out = Path(tmp) / "host.jsonl"
        # the host runs this tree's code, as the root does (not whatever an editable install points at)
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        _run(
            [sys.executable, "-m", "alphanav.tools.cli", *replay_args(str(host_out), str(CHANGE_LOG))], cwd=tmp, env=env
        )
        t0 = time.monotonic()
        chroot(
            root,
            "alphanav " + shlex.join(replay_args("/tmp/arm64.jsonl", f"{SRC}/{CHANGE_LOG.relative_to(ROOT)}")),
            timeout_s=1800,
        )
        figures["replay_seconds"] = round(time.monotonic() - t0, 1)
        arm_out = root / "tmp" / "arm64.jsonl"
        figures["replay"] = compare_states(host_out, arm_out)
        arm_out.unlink()
    _log(f"replay: {figures['replay']}")

    # The demo and a subscriber in the same root, over Zenoh on loopback (port 7447 as the demo's own router).
    # The subscriber starts once the demo says it is ready: under emulation the demo's start takes many seconds.
    t0 = time.monotonic()
    out = chroot(
        root,
        f"""
        rm -f /tmp/demo.err /tmp/echo.jsonl /tmp/echo.err
        alphanav run --duration {DEMO_WAIT_S} > /tmp/demo.out 2> /tmp/demo.err &
        demo=$!
        i=0
        until grep -q event=ready /tmp/demo.err 2>/dev/null || [ $i -ge {DEMO_WAIT_S} ]; do i=$((i + 1)); sleep 1; done
        alphanav echo --vehicle demo --no-multicast-scouting --connect tcp/127.0.0.1:7447 --json --count {DEMO_STATES} \
            --duration {DEMO_WAIT_S} > /tmp/echo.jsonl 2> /tmp/echo.err || true
        kill -INT $demo 2>/dev/null || true
        wait $demo || true
        wc -l < /tmp/echo.jsonl
        """,
        timeout_s=3 * DEMO_WAIT_S,
    )
    received = int(out.split()[-1]) if out.split() else 0
    figures["demo"] = {"states_received": received, "seconds": round(time.monotonic() - t0, 1)}
    if received < DEMO_STATES:
        logs = {name: (root / "tmp" / name).read_text()[-1500:] for name in ("echo.err", "demo.err")}
        raise CheckError(
            f"alphanav echo inside the arm64 root received {received} of {DEMO_STATES} states from the demo:\n"
            + "\n".join(f"--- {name}\n{text}" for name, text in logs.items())
        )
    _log(f"demo: echo received {received} states")
    return figures


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m alphanav.tools.arm64_check", description=__doc__.splitlines()[0])
    parser.add_argument("--cache-dir", help=f"where the arm64 root is kept (default ${ENV} or ~/.cache/alphanav)")
    parser.add_argument("--rebuild", action="store_true", help="build the root again from scratch")
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    args = parser.parse_args(argv)
    rc = in_private_mounts(sys.argv[1:] if argv is None else argv)
    if rc is not None:
        return rc
    cache = cache_dir(args.cache_dir) / "arm64"
    cache.mkdir(parents=True, exist_ok=True)
    t_start = time.monotonic()
    try:
        ensure_host()
        with exclusive(cache):
            # Before anything may remove the root: a /dev left bound inside it would be removed with it.
            clear_stale_mounts(cache / f"{SUITE}-root")
            if args.rebuild:
                shutil.rmtree(cache / f"{SUITE}-root", ignore_errors=True)
            root, build_s = ensure_root(cache)
            with mounted(root):
                build_s += ensure_build_packages(root)
                copy_source(root)
                install_s = install(root)
                figures = run_checks(root)
            arch = _run([CHROOT, str(root), "/usr/bin/uname", "-m"]).stdout.strip()
    except CheckError as exc:
        _log(f"FAILED: {exc}")
        return 1
    figures.update(
        arch=arch,
        root_build_s=round(build_s, 1),
        install_s=round(install_s, 1),
        total_s=round(time.monotonic() - t_start, 1),
    )
    print(json.dumps(figures, indent=2))
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
