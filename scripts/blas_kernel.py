# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Print the OpenBLAS kernel numpy runs on here, or (``--other``) a different one to test under.

numpy's wheels bundle a DYNAMIC_ARCH OpenBLAS that picks its kernel from the CPU; the
environment variable OPENBLAS_CORETYPE forces another. A tolerance set on one CPU can fail on
another kernel (issue #27), so CI runs the pure-core numerics tests once more under a kernel
that is not this machine's own: SandyBridge (AVX, no FMA: the one that differed most from the
Haswell/Zen kernels in the sweep of issue #27), or Prescott (SSE3) where SandyBridge is native.
"""

from __future__ import annotations

import ctypes
import sys

import numpy  # noqa: F401  (loads numpy's OpenBLAS into this process)


def native_kernel() -> str:
    """The kernel name OpenBLAS chose (``"unknown"`` when the library does not say)."""
    with open("/proc/self/maps") as maps:
        libs = sorted({line.split()[-1] for line in maps if "openblas" in line.lower() and ".so" in line})
    for path in libs:
        lib = ctypes.CDLL(path)
        names = ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename", "openblas_get_corename")
        for name in names:
            fn = getattr(lib, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return fn().decode()
    return "unknown"


def main(argv: list[str]) -> int:
    """Print the native kernel, or with ``--other`` the one CI tests under."""
    native = native_kernel()
    if "--other" in argv:
        print("Prescott" if native.lower() == "sandybridge" else "SandyBridge")
    else:
        print(native)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
