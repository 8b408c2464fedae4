#!/usr/bin/env python3
"""Build ROS 2 interface packages with plain CMake against the ros-jazzy wheels in a venv.

    .venv/bin/python tools/build_interfaces.py [--prefix .venv] PKG_DIR [PKG_DIR ...]

Each PKG_DIR is an ament_cmake rosidl package (package.xml + CMakeLists.txt). It is configured,
built and installed into the venv, which the ros-jazzy wheels lay out as an ament prefix
(share/, lib/, include/, the Python packages in site-packages), so `import disco_msgs.msg` works
in any fresh venv process with no environment set up. A package whose sources (and the Python /
wheel versions it was built against) hash to the stamp left by its last install is skipped.

Why this script exists (../shared/notes/stack.md, section ROS 2): the wheels' exported CMake
files name the wheel builder's Python and numpy include directories, which do not exist here, so
they are rewritten to this interpreter's before CMake reads them; and the generator needs the venv
on AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH / PATH.
"""
from __future__ import annotations

import argparse
import glob
import hashlib
import os
import re
import subprocess
import sys
import sysconfig
import time
from importlib import metadata
from pathlib import Path


def wheel_fingerprint() -> str:
    """Versions the generated code depends on: interpreter, numpy and the rosidl wheels."""
    names = sorted(d.metadata["Name"] + "=" + d.version for d in metadata.distributions()
                   if (d.metadata["Name"] or "").lower().startswith(("ros-rosidl", "ros-rclpy", "numpy")))
    return sys.version + "|" + "|".join(names)


def source_hash(pkg: Path) -> str:
    h = hashlib.sha256(wheel_fingerprint().encode())
    for f in sorted(p for p in pkg.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(pkg)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def fix_wheel_include_dirs(prefix: Path) -> int:
    """Point the wheels' exported rosidl_generator_py CMake files at this interpreter's and this
    numpy's include directories (they name /opt/python/cp311-cp311/... of the wheel builder)."""
    import numpy

    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    changed = 0
    for f in glob.glob(str(prefix / "share" / "*" / "cmake" / "export_*__rosidl_generator_py*.cmake")):
        text = Path(f).read_text()
        new = re.sub(r"/[^;\"]*?/include/python3\.\d+", py_inc, text)
        new = re.sub(r"/[^;\"]*?/numpy/(?:_core|core)/include", np_inc, new)
        if new != text:
            Path(f).write_text(new)
            changed += 1
    return changed


def build(pkg: Path, prefix: Path, build_root: Path, jobs: int) -> None:
    name = pkg.name
    stamp = prefix / "share" / name / ".disco_build_stamp"
    digest = source_hash(pkg)
    if stamp.exists() and stamp.read_text().strip() == digest:
        print(f"[build_interfaces] {name}: up to date")
        return
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = str(prefix)
    env["CMAKE_PREFIX_PATH"] = str(prefix)
    env["PATH"] = f"{prefix / 'bin'}:{env.get('PATH', '')}"
    bdir = build_root / name
    t0 = time.monotonic()
    print(f"[build_interfaces] {name}: building (a rosidl package takes 0.5-3 min on 2 cores)", flush=True)
    steps = [
        ["cmake", "-S", str(pkg), "-B", str(bdir), f"-DCMAKE_INSTALL_PREFIX={prefix}",
         f"-DCMAKE_PREFIX_PATH={prefix}", f"-DPython3_EXECUTABLE={prefix / 'bin' / 'python'}",
         "-DBUILD_TESTING=OFF", "-DCMAKE_BUILD_TYPE=Release"],
        ["cmake", "--build", str(bdir), "-j", str(jobs)],
        ["cmake", "--install", str(bdir)],
    ]
    log = bdir.parent / f"{name}.log"
    bdir.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as out:
        for cmd in steps:
            if subprocess.call(cmd, env=env, stdout=out, stderr=subprocess.STDOUT) != 0:
                tail = "".join(open(log).readlines()[-40:])
                sys.exit(f"[build_interfaces] {name}: '{' '.join(cmd[:2])}' failed; last lines of {log}:\n{tail}")
    stamp.write_text(digest + "\n")
    print(f"[build_interfaces] {name}: installed into {prefix} in {time.monotonic() - t0:.0f} s")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("packages", nargs="+", type=Path)
    ap.add_argument("--prefix", type=Path, default=Path(sys.prefix))
    ap.add_argument("--build-dir", type=Path, default=Path("build/interfaces"))
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    a = ap.parse_args(argv)
    prefix = a.prefix.resolve()
    fixed = fix_wheel_include_dirs(prefix)
    if fixed:
        print(f"[build_interfaces] rewrote the include dirs of {fixed} wheel CMake files")
    for pkg in a.packages:
        build(pkg.resolve(), prefix, a.build_dir.resolve(), a.jobs)


if __name__ == "__main__":
    main()
