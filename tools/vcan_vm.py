"""``alphanav vcan-vm``: run a command inside a small qemu VM whose kernel has a real SocketCAN ``vcan0``.

The development and CI machines run a kernel without CAN (``socket(AF_CAN, ...)`` fails with errno 97). This
tool boots Debian's own kernel under qemu with software emulation (TCG; a KVM guest hangs on these machines),
shares the host's whole root file system into the guest over 9p, and runs the command inside the guest, chrooted
into the host's files: the same Python, virtual environment, repository and can-utils. Before the command runs,
``vcan0`` exists and is up. The guest writes the command's exit status to a result file on the shared file
system (qemu does not return it), and this tool exits with it.

What it needs it installs when missing (as root, with apt): the Debian packages ``qemu-system-x86``
(without recommends), ``busybox-static``, ``cpio`` and ``can-utils``; and the kernel package that
``linux-image-amd64`` depends on, downloaded by its exact name with ``apt-get download`` and unpacked with
``dpkg -x`` into the cache (never installed on the host): ``vcan-vm/`` under ``--cache-dir``,
``$ALPHANAV_CACHE_DIR`` or ``~/.cache/alphanav`` (:mod:`alphanav.tools.cache`). The initramfs (busybox, the kernel
modules in dependency order, an ``/init``) is built there once and reused.

Inside the guest ``/dev/shm`` is a fresh tmpfs and ``TMPDIR`` a folder of this run in the cache
(removed afterwards), so guest runs do not litter the host's ``/tmp``; everything else is the host's files.

Usage: ``alphanav vcan-vm [--timeout S] [--env NAME ...] -- COMMAND [ARGS ...]``
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import lzma
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from alphanav.tools.cache import ENV, cache_dir

#: Debian package -> a file it installs (present means installed).
PACKAGES: dict[str, str] = {
    "qemu-system-x86": "/usr/bin/qemu-system-x86_64",
    "busybox-static": "/bin/busybox",
    "cpio": "/usr/bin/cpio",
    "can-utils": "/usr/bin/canplayer",
}

#: The kernel modules the guest needs; their dependencies are found in the modules' own ``depends=`` field.
TARGET_MODULES = ("virtio_pci", "9pnet_virtio", "9p", "can_raw", "can_dev", "vcan")

#: Environment variables passed into the guest (plus any named with ``--env`` and every ``ALPHANAV_*``).
PASSED_ENV = ("PATH", "VIRTUAL_ENV", "PYTHONPATH", "CI", "TERM", "LANG", "PYTHONHASHSEED")

INIT = """#!/bin/busybox sh
# /init of the alphanav vcan-vm initramfs: modules, the host's root over 9p, then the guest script in a chroot.
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
for m in $(cat /modules.order); do insmod "/mods/$m" || echo "vcan-vm: insmod $m failed"; done
mkdir -p /host
mount -t 9p -o trans=virtio,version=9p2000.L,msize=512000,cache=loose hostroot /host || echo "vcan-vm: 9p mount failed"
mount -t proc proc /host/proc
mount -t sysfs sys /host/sys
mount -t devtmpfs dev /host/dev
script=$(sed -n 's/.*alphanav\\.script=\\([^ ]*\\).*/\\1/p' /proc/cmdline)
chroot /host /bin/sh "$script"
sync
poweroff -f
"""


class VmError(Exception):
    """The VM could not be prepared or booted (not a failure of the guest command: that is its exit status)."""


@dataclass(frozen=True)
class Kernel:
    """An unpacked Debian kernel package: its version, ``vmlinuz`` and module tree."""

    version: str
    vmlinuz: Path
    modules: Path  # .../lib/modules/<version>


def _log(text: str) -> None:
    print(f"vcan-vm: {text}", file=sys.stderr, flush=True)


class _Apt:
    """apt-get, with ``apt-get update`` run at most once per process and only when something is missing."""

    def __init__(self) -> None:
        self._updated = False

    def update_once(self) -> None:
        if not self._updated:
            _log("apt-get update")
            _run(["apt-get", "update", "-q"])
            self._updated = True

    def install(self, packages: Sequence[str]) -> None:
        self.update_once()
        _log(f"installing {' '.join(packages)}")
        _run(
            ["apt-get", "install", "-y", "-q", "--no-install-recommends", *packages],
            env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"},
        )


def _run(cmd: Sequence[str], *, cwd: Path | None = None, env: Mapping[str, str] | None = None) -> str:
    try:
        done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    except OSError as exc:
        raise VmError(f"cannot run {cmd[0]}: {exc}") from exc
    if done.returncode != 0:
        raise VmError(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
    return done.stdout


def ensure_packages(apt: _Apt) -> None:
    """Install the Debian packages the VM needs, when a file they provide is missing."""
    missing = [pkg for pkg, path in PACKAGES.items() if not Path(path).exists()]
    if missing:
        if os.geteuid() != 0:
            raise VmError(f"missing Debian packages {missing}; install them as root: apt-get install {missing}")
        apt.install(missing)


def _kernel_package_name(apt: _Apt) -> str:
    """The concrete kernel package ``linux-image-amd64`` depends on (for example ``linux-image-6.1.0-58-amd64``)."""
    apt.update_once()  # an old package list names a kernel the mirror no longer has
    out = _run(["apt-cache", "depends", "linux-image-amd64"])
    names = re.findall(r"Depends:\s*(linux-image-[0-9][\w.+-]*)", out)
    if not names:
        raise VmError(f"apt-cache depends linux-image-amd64 names no kernel package:\n{out}")
    return names[0]


def ensure_kernel(apt: _Apt, cache: Path) -> Kernel:
    """Download (once) and unpack Debian's kernel into ``cache``, without installing it on the host."""
    marker = cache / "kernel-package"
    if not marker.exists():
        name = _kernel_package_name(apt)
        download = cache / "download"
        shutil.rmtree(download, ignore_errors=True)
        download.mkdir(parents=True)
        _log(f"apt-get download {name}")
        _run(["apt-get", "download", name], cwd=download)  # the exact name: never a glob (every version)
        debs = sorted(download.glob("*.deb"))
        if len(debs) != 1:
            raise VmError(f"expected one .deb from apt-get download {name}, found {[d.name for d in debs]}")
        tree = cache / "kernel"
        shutil.rmtree(tree, ignore_errors=True)
        _run(["dpkg", "-x", str(debs[0]), str(tree)])
        debs[0].unlink()
        marker.write_text(name + "\n")
    return _find_kernel(cache / "kernel")


def _find_kernel(tree: Path) -> Kernel:
    images = sorted((tree / "boot").glob("vmlinuz-*"))
    if not images:
        raise VmError(f"no boot/vmlinuz-* in {tree}; delete {tree.parent} to download the kernel again")
    version = images[-1].name.removeprefix("vmlinuz-")
    for base in (tree / "lib" / "modules", tree / "usr" / "lib" / "modules"):
        if (base / version).is_dir():
            return Kernel(version=version, vmlinuz=images[-1], modules=base / version)
    raise VmError(f"no module tree for kernel {version} in {tree}")


def _module_name(path: Path) -> str:
    return path.name.split(".ko")[0].replace("-", "_")


def module_load_order(kernel: Kernel, targets: Sequence[str] = TARGET_MODULES) -> list[Path]:
    """The module files to load, dependencies first (busybox ``insmod`` resolves nothing by itself).

    The .deb ships no ``modules.dep``; each module's ``.modinfo`` section names its dependencies
    (``depends=a,b``), which is all a topological order needs. Modules built into the kernel have no file and
    are skipped.
    """
    files = {_module_name(p): p for p in kernel.modules.rglob("*.ko*") if re.search(r"\.ko(\.xz|\.zst)?$", p.name)}
    builtin_file = kernel.modules / "modules.builtin"
    builtin = (
        {_module_name(Path(line)) for line in builtin_file.read_text().split()} if builtin_file.exists() else set()
    )
    order: list[Path] = []
    state: dict[str, str] = {}

    def visit(name: str) -> None:
        if state.get(name) == "done":
            return
        if state.get(name) == "visiting":
            raise VmError(f"circular module dependency at {name}")
        path = files.get(name)
        if path is None:
            if name in builtin:
                return
            raise VmError(f"kernel {kernel.version} has no module {name} (not a file, not built in)")
        state[name] = "visiting"
        match = re.search(rb"(?:^|\x00)depends=([^\x00]*)\x00", _module_bytes(path))
        for dep in match.group(1).decode().split(",") if match else []:
            if dep:
                visit(dep.replace("-", "_"))
        state[name] = "done"
        order.append(path)

    for target in targets:
        visit(target)
    return order


def _module_bytes(path: Path) -> bytes:
    """The module as an ELF object: busybox ``insmod`` reads neither ``.ko.xz`` nor ``.ko.zst``."""
    if path.name.endswith(".xz"):
        return lzma.decompress(path.read_bytes())
    if path.name.endswith(".zst"):
        return subprocess.run(["zstd", "-dc", str(path)], capture_output=True, check=True).stdout
    return path.read_bytes()


def build_initramfs(kernel: Kernel, cache: Path) -> Path:
    """Pack busybox, the modules and ``/init`` into a gzip'd newc cpio archive (cached by content)."""
    modules = module_load_order(kernel)
    key = hashlib.sha256("\n".join([INIT, kernel.version, *map(str, modules)]).encode()).hexdigest()[:16]
    target = cache / f"initrd-{key}.gz"
    if target.exists():
        return target
    stage = cache / "initrd-stage"
    shutil.rmtree(stage, ignore_errors=True)
    for sub in ("bin", "mods", "proc", "sys", "dev", "host"):
        (stage / sub).mkdir(parents=True)
    shutil.copy2("/bin/busybox", stage / "bin" / "busybox")
    names = []
    for path in modules:
        name = path.name.split(".ko")[0] + ".ko"
        (stage / "mods" / name).write_bytes(_module_bytes(path))
        names.append(name)
    (stage / "modules.order").write_text("\n".join(names) + "\n")
    (stage / "init").write_text(INIT)
    (stage / "init").chmod(0o755)
    listing = "\n".join(sorted(str(p.relative_to(stage)) for p in stage.rglob("*"))) + "\n"
    archive = subprocess.run(
        ["cpio", "-o", "-H", "newc", "--quiet"], cwd=stage, input=listing.encode(), capture_output=True, check=False
    )
    if archive.returncode != 0:
        raise VmError(f"cpio failed: {archive.stderr.decode(errors='replace')}")
    target.write_bytes(gzip.compress(archive.stdout, compresslevel=6))
    shutil.rmtree(stage)
    for old in cache.glob("initrd-*.gz"):  # those of an earlier /init or kernel
        if old != target:
            old.unlink()
    _log(f"initramfs {target.name}: {len(names)} modules")
    return target


def guest_script(command: Sequence[str], *, cwd: Path, env: Mapping[str, str], result: Path, tmp: Path) -> str:
    """The shell script the guest runs, chrooted into the host's files: vcan0 up, then the command.

    ``tmp`` becomes the guest's TMPDIR (on the shared file system, removed by the host afterwards); the host's
    /tmp stays visible, since the repository itself may live there.
    """
    exports = "".join(f"export {name}={shlex.quote(value)}\n" for name, value in sorted(env.items()))
    return f"""# generated by tools/vcan_vm.py
export HOME=/root
export TMPDIR={shlex.quote(str(tmp))}
{exports}mkdir -p /dev/shm && mount -t tmpfs shm /dev/shm
ip link add dev vcan0 type vcan && ip link set up vcan0 || echo "vcan-vm: could not create vcan0"
cd {shlex.quote(str(cwd))} || exit 1
{shlex.join(command)}
echo $? > {shlex.quote(str(result))}
"""


def run_in_vm(
    command: Sequence[str],
    *,
    cwd: Path | None = None,
    env_names: Sequence[str] = (),
    timeout_s: float = 600.0,
    memory_mb: int = 2048,
    cpus: int = 2,
    cache: Path | None = None,
) -> int:
    """Boot the VM, run ``command`` inside it with ``vcan0`` up, and return the command's exit status.

    Raises
    ------
    VmError
        When the VM cannot be prepared, does not finish within ``timeout_s``, or ends without a result.
    """
    if not command:
        raise VmError("no command to run inside the VM")
    cache = (cache or cache_dir()) / "vcan-vm"
    cache.mkdir(parents=True, exist_ok=True)
    apt = _Apt()
    ensure_packages(apt)
    kernel = ensure_kernel(apt, cache)
    initrd = build_initramfs(kernel, cache)

    run_dir = cache / "runs" / f"{os.getpid()}-{time.monotonic_ns()}"
    run_dir.mkdir(parents=True)
    result = run_dir / "rc"
    script = run_dir / "guest.sh"
    names = {*PASSED_ENV, *env_names, *(n for n in os.environ if n.startswith("ALPHANAV_"))}
    env = {n: os.environ[n] for n in names if n in os.environ}
    tmp = run_dir / "tmp"
    tmp.mkdir()
    script.write_text(guest_script(command, cwd=(cwd or Path.cwd()).resolve(), env=env, result=result, tmp=tmp))
    qemu = [
        "qemu-system-x86_64",
        *("-accel", "tcg,thread=multi", "-cpu", "max", "-m", str(memory_mb), "-smp", str(cpus)),
        *("-kernel", str(kernel.vmlinuz), "-initrd", str(initrd)),
        # no crypto self-tests at boot: nothing here needs them, they were 11 s of a 19 s boot, and on a loaded host
        # one (cryptomgr_test) was seen spinning for 9 minutes (soft lockup) before the command ever ran
        *("-append", f"console=ttyS0 quiet cryptomgr.notests alphanav.script={script}"),
        *("-nographic", "-no-reboot", "-nic", "none"),
        *("-fw_cfg", "name=etc/sercon-port,string=0"),  # no SeaBIOS output (it clears the terminal)
        *("-virtfs", "local,path=/,mount_tag=hostroot,security_model=none,multidevs=remap,id=h0"),
    ]
    t0 = time.monotonic()
    _log(f"booting kernel {kernel.version} (TCG), running: {shlex.join(command)}")
    try:
        subprocess.run(qemu, stdin=subprocess.DEVNULL, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired as exc:
        raise VmError(f"the VM did not finish within {timeout_s:.0f} s") from exc
    except OSError as exc:
        raise VmError(f"cannot start qemu: {exc}") from exc
    elapsed = time.monotonic() - t0
    try:
        text = result.read_text().strip()
    except OSError as exc:
        raise VmError(f"the guest wrote no result file ({result}) after {elapsed:.1f} s: see the output above") from exc
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)
    _log(f"guest command exited {text} after {elapsed:.1f} s")
    return int(text) if text.isdigit() else 1


def configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``alphanav vcan-vm``."""
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds before the VM is killed (600)")
    parser.add_argument("--memory-mb", type=int, default=2048, help="guest memory, MiB (2048)")
    parser.add_argument("--cpus", type=int, default=2, help="guest CPUs (2)")
    parser.add_argument("--env", action="append", default=[], metavar="NAME", help="pass this variable in")
    parser.add_argument(
        "--cache-dir", help=f"where the kernel and initramfs are kept (default ${ENV} or ~/.cache/alphanav)"
    )
    parser.add_argument("command", nargs=argparse.REMAINDER, help="-- COMMAND [ARGS ...] to run in the guest")


def run(args: argparse.Namespace) -> int:
    """Run the command in the VM; the exit status is the guest command's (or 2 when the VM failed)."""
    command = list(args.command)
    if command and command[0] == "--":
        command = command[1:]
    try:
        return run_in_vm(
            command,
            env_names=args.env,
            timeout_s=args.timeout,
            memory_mb=args.memory_mb,
            cpus=args.cpus,
            cache=cache_dir(args.cache_dir),
        )
    except VmError as exc:
        _log(f"error: {exc}")
        return 2


if __name__ == "__main__":
    _parser = argparse.ArgumentParser(prog="python -m alphanav.tools.vcan_vm", description=__doc__.splitlines()[0])
    configure(_parser)
    raise SystemExit(run(_parser.parse_args()))
