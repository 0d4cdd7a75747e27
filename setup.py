"""The C core (cranebrake/core/*.c), built at install as one shared library inside the package,
cranebrake/_cbcore*.so, which cranebrake/_core.py loads with ctypes (it exports no Python module); and the
host's master loop (cranebrake_fmi/cmaster/cb_master.c) as cranebrake_fmi/_cbmaster*.so, which
cranebrake_fmi/native_loop.py loads the same way."""
from pathlib import Path

from setuptools import Extension, setup

CORE = Path("cranebrake") / "core"
FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fPIC",
         "-g0"]  # no debug info: it names the build folder, and the FMUs bundle this library byte for byte

MASTER = Path("cranebrake_fmi") / "cmaster"   # the host's master loop (cranebrake_fmi/loop.py), not FMU code

setup(ext_modules=[Extension("cranebrake._cbcore", sources=sorted(str(p) for p in CORE.glob("*.c")),
                             depends=sorted(str(p) for p in CORE.glob("*.h")),
                             extra_compile_args=FLAGS, libraries=["m"]),
                   Extension("cranebrake_fmi._cbmaster", sources=[str(MASTER / "cb_master.c")],
                             depends=[str(MASTER / "cb_master.h")], extra_compile_args=FLAGS)])
