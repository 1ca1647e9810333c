"""The VM tool's own logic: module load order from the modules' depends= fields, and the guest script."""

from __future__ import annotations

import lzma
from pathlib import Path

import pytest

from alphanav.tools.vcan_vm import Kernel, VmError, guest_script, module_load_order


def _module(path: Path, depends: str, *, xz: bool = False) -> None:
    """A stand-in .ko: busybox insmod is not run here, only the .modinfo strings are read."""
    body = b"\x7fELF" + b"\x00" * 16 + b"license=GPL\x00depends=" + depends.encode() + b"\x00vermagic=6.1.0\x00"
    path.parent.mkdir(parents=True, exist_ok=True)
    if xz:
        path.with_name(path.name + ".xz").write_bytes(lzma.compress(body))
    else:
        path.write_bytes(body)


def _kernel(tmp_path: Path) -> Kernel:
    mods = tmp_path / "lib" / "modules" / "6.1.0-test"
    k = mods / "kernel"
    _module(k / "drivers/virtio/virtio_ring.ko", "")
    _module(k / "drivers/virtio/virtio.ko", "virtio_ring")
    _module(k / "drivers/virtio/virtio_pci.ko", "virtio,virtio_ring")
    _module(k / "net/9p/9pnet.ko", "")
    _module(k / "net/9p/9pnet_virtio.ko", "9pnet,virtio_ring,virtio", xz=True)
    _module(k / "fs/9p/9p.ko", "9pnet,netfs")
    _module(k / "fs/netfs/netfs.ko", "")
    _module(k / "net/can/can.ko", "")
    _module(k / "net/can/can-raw.ko", "can")
    _module(k / "drivers/net/can/dev/can-dev.ko", "")
    _module(k / "drivers/net/can/vcan.ko", "")
    (mods / "modules.builtin").write_text("kernel/lib/crc32.ko\n")
    return Kernel(version="6.1.0-test", vmlinuz=tmp_path / "vmlinuz", modules=mods)


def test_modules_load_dependencies_first(tmp_path: Path) -> None:
    order = [p.name for p in module_load_order(_kernel(tmp_path))]
    assert sorted(order) == sorted(
        ["virtio_ring.ko", "virtio.ko", "virtio_pci.ko", "9pnet.ko", "9pnet_virtio.ko.xz", "netfs.ko", "9p.ko",
         "can.ko", "can-raw.ko", "can-dev.ko", "vcan.ko"]
    )  # fmt: skip
    for before, after in [("virtio_ring.ko", "virtio.ko"), ("virtio.ko", "virtio_pci.ko"), ("netfs.ko", "9p.ko"),
                          ("9pnet.ko", "9pnet_virtio.ko.xz"), ("can.ko", "can-raw.ko")]:  # fmt: skip
        assert order.index(before) < order.index(after)


def test_a_missing_module_is_named(tmp_path: Path) -> None:
    kernel = _kernel(tmp_path)
    (kernel.modules / "kernel/drivers/net/can/vcan.ko").unlink()
    with pytest.raises(VmError, match="has no module vcan"):
        module_load_order(kernel)


def test_builtin_dependencies_need_no_file(tmp_path: Path) -> None:
    kernel = _kernel(tmp_path)
    _module(kernel.modules / "kernel/drivers/net/can/vcan.ko", "crc32")
    assert [p.name for p in module_load_order(kernel, targets=("vcan",))] == ["vcan.ko"]


def test_guest_script_brings_vcan0_up_runs_the_command_and_writes_its_status(tmp_path: Path) -> None:
    text = guest_script(
        ["python", "-m", "pytest", "-k", "a b"], cwd=tmp_path, env={"CI": "true"}, result=tmp_path / "rc", tmp=tmp_path
    )
    lines = text.splitlines()
    assert "export CI=true" in lines and f"export TMPDIR={tmp_path}" in lines
    assert not any(line.startswith("mount -t tmpfs tmp /tmp") for line in lines)  # the repository may be there
    assert "ip link add dev vcan0 type vcan && ip link set up vcan0" in text
    assert f"cd {tmp_path} || exit 1" in lines
    assert "python -m pytest -k 'a b'" in lines  # quoted for the shell
    assert lines[-1] == f"echo $? > {tmp_path / 'rc'}"
    assert lines.index("python -m pytest -k 'a b'") == len(lines) - 2
