"""Build of the compiled kernel (C through cffi, API mode): ``setup.py`` names :data:`ffibuilder`; for a checkout
installed before the kernel existed, ``python -m alphanav.estimator.kernel.build`` compiles it in place.

Flags: ``-O3`` and ``-ffp-contract=off`` (no fused multiply-add: GCC contracts by default on aarch64, which would
change the results' last bits between machines and away from the numpy reference); ``-fno-builtin-pow`` keeps
``pow(x, 2.0)`` the libm call that Python's ``x ** 2`` makes, not ``x * x``. No ``-ffast-math``, no ``-march``: the
same source gives the same numbers on every x86_64 and aarch64 machine with the same libm. The build needs a C
compiler and nothing from the network. -O3 vectorizes the row sums of the covariance products, which keeps every
element's order of operations (no reassociation without -ffast-math): the same bits as -O2, checked.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

import cffi

HERE = Path(__file__).resolve().parent
MODULE = "alphanav.estimator.kernel._ckernel"
CFLAGS = ["-std=c99", "-O3", "-ffp-contract=off", "-fno-builtin-pow", "-fno-fast-math"]


#: The headers (their declarations, in this order) and the sources of the one extension: the epoch kernel and the
#: recovery's yaw filters (issue 18), and the loop over a run of epochs (the batch replay), in files of their own.
HEADERS = ("kernel.h", "yaw_gsf.h", "block.h")
SOURCES = ("kernel.c", "yaw_gsf.c", "block.c")


def _cdef() -> str:
    """The headers without their preprocessor lines: the declarations cffi needs."""
    text = "\n".join((HERE / name).read_text() for name in HEADERS)
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


def make_ffibuilder(source_dir: str) -> cffi.FFI:
    """The builder, with the C source found under ``source_dir`` (relative for setup.py, which wants relative
    source paths; absolute for the in-place build)."""
    ffi = cffi.FFI()
    ffi.cdef(_cdef())
    ffi.set_source(
        MODULE,
        "".join(f'#include "{name}"\n' for name in HEADERS),
        sources=[f"{source_dir}/{name}" for name in SOURCES],
        include_dirs=[source_dir],
        depends=[f"{source_dir}/{name}" for name in HEADERS],
        extra_compile_args=CFLAGS,
        libraries=["m"],
        # a machine without a compiler still installs alphanav: the estimator then runs its numpy path
        optional=True,
    )
    return ffi


#: What ``setup.py``'s ``cffi_modules`` builds (paths relative to the project root, where setup.py runs).
ffibuilder = make_ffibuilder("estimator/kernel")


def build_in_place() -> Path:
    """Compile the kernel into this directory (beside kernel.c); returns the built file."""
    with tempfile.TemporaryDirectory() as tmp:
        built = Path(make_ffibuilder(str(HERE)).compile(tmpdir=tmp, verbose=False))
        target = HERE / built.name
        shutil.copyfile(built, target)
    return target


if __name__ == "__main__":
    print(build_in_place())
    sys.exit(0)
