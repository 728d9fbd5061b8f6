# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Rewrite the build-host Python paths hard-coded in the ROS 2 wheels' CMake files.

The Kilted wheels on PyPI were built in a manylinux container whose Python lived
under /opt/python/cp311-cp311; their exported *.cmake files name its include
directory and numpy's include directory. CMake refuses non-existent include
paths at the generate step, so we point them at this interpreter's paths.
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

import numpy


def fix(prefix: Path) -> int:
    """Rewrite every *.cmake under ``prefix/share``; return the number of files changed."""
    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    pat_np = re.compile(
        r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/(_core|core)/include"
    )
    pat_py = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
    changed = 0
    for f in (prefix / "share").rglob("*.cmake"):
        text = f.read_text(errors="surrogateescape")
        new = pat_py.sub(py_inc, pat_np.sub(np_inc, text))
        if new != text:
            f.write_text(new, errors="surrogateescape")
            changed += 1
    return changed


if __name__ == "__main__":
    n = fix(Path(sys.argv[1]))
    print(f"[setup] fixed {n} CMake file(s)")
