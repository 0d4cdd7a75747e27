"""What goes into a cranebrake FMU besides modelDescription.xml: the bundled Python package and the binary.

``fmu_src/`` is the package data ``cranebrake_fmi.fmu_src`` (:mod:`.sources`).

* :func:`stage_bundle` — ``resources/cranebrake_fmu/``: ``__init__.py`` (``fmu_src/bundle_init.py``), the
  runtime (``fmi2_runtime.py``, ``fmi_table.py``; FMI 3.0 also ``fmi3_runtime.py``), the model's glue
  script, and of the library ``cranebrake`` only the modules the glue imports (transitively, relative
  imports; nothing that needs matplotlib), with the built C core (``_cbcore.so``) when ``_core.py`` is one;
* :func:`load_model` — imports a staged bundle under a private module name (as the FMU binary does) and
  returns its slave class, so the build reads VARIABLES and the start values from the code it ships;
* :func:`compile_binary` — ``binaries/linux64/<model>.so`` (FMI 3.0: ``binaries/x86_64-linux/``) from
  ``fmu_src/runtime/fmi2_python.c`` or ``fmi3_python.c`` plus the shared ``fmu_instance.c`` and
  ``python_loader.c``, with the system C compiler and the FMI headers FMPy ships (``fmpy/c-code``; the
  FMI 3.0 ones are BSD-2-Clause, not copied here).
"""
from __future__ import annotations

import ast
import hashlib
import importlib.resources
import importlib.util
import os
import py_compile
import shlex
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

from .sources import FMU_SRC, RUNTIME_C, library_dir

PACKAGE = "cranebrake_fmu"          # resources/<PACKAGE>/ (fmu_src/runtime/fmu_instance.h knows the name)
#: per FMI version: the runtime modules bundled and the C sources of the binary
RUNTIME_MODULES = {2: ("fmi2_runtime.py", "fmi_table.py"),
                   3: ("fmi2_runtime.py", "fmi3_runtime.py", "fmi_table.py")}
C_SOURCES = {2: ("fmi2_python.c", "fmu_instance.c", "python_loader.c"),
             3: ("fmi3_python.c", "fmu_instance.c", "python_loader.c")}
#: per FMI version: the binaries/ folder of this platform (FMI 3.0 names platforms <arch>-<os>)
PLATFORM_DIRS = {2: "linux64", 3: "x86_64-linux"}
CFLAGS = ["-std=c11", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden"]


class PackagingError(RuntimeError):
    pass


# ------------------------------------------------------------------------------------------ bundle
def _relative_imports(path: Path, package: tuple[str, ...]) -> set[tuple[str, ...]]:
    """Module paths (relative to the bundle root) that `path` imports relatively, anywhere in it."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[:len(package) - (node.level - 1)]
            target = base + tuple(node.module.split(".")) if node.module else base
            found.add(target)
            found.update(target + (alias.name,) for alias in node.names)   # `from .pkg import module`
    return found


def _key(tree: dict, parts: tuple[str, ...]) -> str | None:
    """The bundle path of module `parts` (a module file or a package's __init__.py), if bundled."""
    for key in ("/".join(parts) + ".py", "/".join(parts + ("__init__",)) + ".py"):
        if parts and key in tree:
            return key
    return None


def bundled_files(script: Path, fmi_version: int = 2) -> dict[str, Path]:
    """{path inside resources/cranebrake_fmu: source file} for the FMI `fmi_version` FMU of glue script
    `script`: the package init, the runtime, the glue and the library modules reachable from them."""
    roots = {"__init__.py": FMU_SRC / "bundle_init.py", script.name: script}
    roots.update({name: FMU_SRC / name for name in RUNTIME_MODULES[fmi_version]})
    tree = dict(roots)
    library = library_dir()
    for path in library.rglob("*.py"):
        if "__pycache__" not in path.parts:
            tree[path.relative_to(library.parent).as_posix()] = path
    files, todo = {}, list(roots)
    while todo:
        name = todo.pop()
        if name in files:
            continue
        files[name] = tree[name]
        parts = Path(name).with_suffix("").parts
        package = parts[:-1]                         # a module's package; a package's __init__: itself
        for target in _relative_imports(tree[name], package):
            for i in range(1, len(target) + 1):      # importing a.b.c imports a and a.b first
                key = _key(tree, target[:i])
                if key is not None and key not in files:
                    todo.append(key)
    if "cranebrake/_core.py" in files:  # the C core it loads, under the name every CPython's loader accepts
        from cranebrake._core import library_path
        files["cranebrake/_cbcore.so"] = library_path(library)
    return dict(sorted(files.items()))


def stage_bundle(script: Path, dest: Path, fmi_version: int = 2) -> Path:
    """Copy the bundle of `script` to dest/cranebrake_fmu/; returns that folder.

    Every module is also compiled for this Python (``__pycache__/*.cpython-3XY.pyc``, checked-hash
    pycs, PEP 552: valid whatever the file times after unzipping, ignored by other Python versions and
    when the source changes), so an instance does not compile its bundle again (FMPy extracts every
    ``simulate_fmu`` into a new folder). The file name compiled in is the bundle's (``cranebrake_fmu/...``), not
    the staging folder's, so two builds of the same code are byte-identical, GUID and binary too; the import
    system puts the extracted file's path back when it loads the pyc."""
    root = dest / PACKAGE
    for name, source in bundled_files(script, fmi_version).items():
        target = root / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)
        if target.suffix != ".py":
            continue
        py_compile.compile(str(target), cfile=importlib.util.cache_from_source(str(target)), dfile=f"{PACKAGE}/{name}",
                           doraise=True, invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
    return root


def load_model(bundle: Path, model: str):
    """The slave class `model` of a staged bundle, imported under a private name (as the FMU does)."""
    name = f"_cranebrake_fmu_build_{model}_{uuid.uuid4().hex}"
    spec = importlib.util.spec_from_file_location(name, bundle / "__init__.py",
                                                  submodule_search_locations=[str(bundle)])
    package = importlib.util.module_from_spec(spec)
    sys.modules[name] = package
    spec.loader.exec_module(package)
    module = importlib.import_module(f"{name}.{model}")
    if not hasattr(module, model):
        raise PackagingError(f"{bundle / (model + '.py')}: no class {model} (the class is named like the file)")
    return getattr(module, model), module


def content_guid(*parts: bytes) -> str:
    """A GUID that changes whenever the FMU's description or code changes (reproducible builds)."""
    digest = hashlib.sha256(b"\0".join(parts)).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16], version=5)) + "}"


def tree_digest(folder: Path) -> bytes:
    h = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(path.relative_to(folder).as_posix().encode() + b"\0" + path.read_bytes())
    return h.digest()


# ------------------------------------------------------------------------------------------ binary
def fmi_headers(fmi_version: int = 2) -> Path:
    """The folder of FMPy's copy of the FMI headers (fmi2Functions.h ..., fmi3Functions.h ...)."""
    try:
        import fmpy
    except ImportError:
        raise PackagingError(f"the FMI {fmi_version}.0 headers are taken from FMPy's package (fmpy/c-code): "
                             "pip install fmpy") from None
    include = Path(str(importlib.resources.files(fmpy))) / "c-code"
    if not (include / f"fmi{fmi_version}Functions.h").is_file():
        raise PackagingError(f"no fmi{fmi_version}Functions.h in {include}")
    return include


def header_licence(fmi_version: int) -> str:
    """The licence notice of the FMI headers the binary is compiled with (BSD-2-Clause: a binary must
    reproduce it in its documentation), as the header states it."""
    text = (fmi_headers(fmi_version) / f"fmi{fmi_version}Functions.h").read_text()
    start = text.find("Copyright (C)")
    rule = "-" * 20
    end = text.find(rule, text.find(rule, start) + len(rule)) if start >= 0 else -1
    if start < 0 or end < 0 or "BSD" not in text[start:end]:
        raise PackagingError(f"no BSD licence notice found in fmi{fmi_version}Functions.h")
    notice = text[start:text.index("\n", end)]
    platform_header = {2: "fmi2TypesPlatform.h", 3: "fmi3PlatformTypes.h"}[fmi_version]
    return (f"The FMU binary is compiled with the FMI {fmi_version}.0 C headers (fmi{fmi_version}Functions.h, "
            f"fmi{fmi_version}FunctionTypes.h, {platform_header}, as shipped with FMPy); their "
            f"licence:\n\n" + "\n".join(line.strip() for line in notice.splitlines()) + "\n")


INSTALL_CC = "install one (Debian/Ubuntu: apt install gcc; RHEL/Fedora: dnf install gcc) or set CC"


def c_compiler() -> list[str]:
    """The C compiler command: $CC (split like a shell word list), else cc or gcc on PATH."""
    given = os.environ.get("CC", "").strip()
    if given:
        cmd = shlex.split(given)
        if not shutil.which(cmd[0]):
            raise PackagingError(f"CC={given}: {cmd[0]} is not an executable command; the C compiler builds "
                                 f"the FMU binaries: {INSTALL_CC} to one that is")
        return cmd
    found = shutil.which("cc") or shutil.which("gcc")
    if not found:
        raise PackagingError(f"no C compiler (cc or gcc) on PATH: it builds the FMU binaries; {INSTALL_CC}")
    return [found]


def compile_binary(model: str, guid: str, out: Path, fmi_version: int = 2) -> Path:
    """binaries/<PLATFORM_DIRS[fmi_version]>/<model>.so (exports only fmi2* or fmi3*, linked with -ldl only,
    not with libpython)."""
    if not sys.platform.startswith("linux"):
        raise PackagingError("the FMU binary is built for Linux x86-64 only (see docs/importing.md)")
    cc = c_compiler()
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [*cc, *CFLAGS, f"-I{fmi_headers(fmi_version)}", f'-DMODEL_IDENTIFIER="{model}"', f'-DMODEL_GUID="{guid}"',
           "-o", str(out), *(str(RUNTIME_C / c) for c in C_SOURCES[fmi_version]), "-ldl"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode:
        raise PackagingError(f"compiling {out.name} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    return out
