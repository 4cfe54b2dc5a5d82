"""Rewrite the build machine's Python include paths baked into the ROS wheels' CMake exports.

The `ros-*` wheels were built against /opt/python/cp311-cp311; their `*Export.cmake` files name
that interpreter's include dirs, so any interface package build fails with "includes non-existent
path" until they point at this interpreter's. Idempotent.
"""

from __future__ import annotations

import pathlib
import re
import sys
import sysconfig

import numpy


def main(venv: str) -> int:
    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    patterns = [
        (re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+"), py_include),
        (re.compile(r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include"), np_include),
        (re.compile(r"/[^;\"]*?/site-packages/numpy/_core/include"), np_include),
    ]
    changed = 0
    for path in pathlib.Path(venv, "share").glob("*/cmake/*.cmake"):
        text = path.read_text()
        new = text
        for pat, repl in patterns:
            new = pat.sub(repl, new)
        if new != text:
            path.write_text(new)
            changed += 1
    print(f"[fix_ros_wheels] rewrote include paths in {changed} CMake files")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
