"""Build the cranebrake FMUs and the CraneBrake SSP (the command line of ``build_fmu.py``; the steps:
:mod:`cranebrake_fmi.fmu_build`)."""
from __future__ import annotations

import argparse
import sys
import tempfile
import zipfile
from pathlib import Path

from . import native, packaging
from .cross_check import write_cross_check
from .description import DEFAULT_EXPERIMENT, DESCRIPTIONS, TYPE_NAMES, VERSION_DIRS
from .sources import FMU_SRC, BuildError, package_version
from .ssp import pack_ssp

#: FMU scripts, built in this order (missing ones are skipped).
FMU_SCRIPTS = ["CranePlant.py", "CraneBrakePlanner.py", "EStopSchedule.py"]

#: requirements.txt placed in every FMU's resources/: what the host's Python needs (not bundled).
FMU_REQUIREMENTS = ["numpy>=1.26", "scipy>=1.11"]


def extra_fmu_files(model: str) -> dict[str, bytes]:
    """{path in the zip: contents} of files added to every FMU besides the model description, the
    binary and resources/cranebrake_fmu/ (the place for e.g. a documentation/ folder)."""
    return {"resources/requirements.txt": ("\n".join(FMU_REQUIREMENTS) + "\n").encode()}


def build_fmu(script: Path, build_dir: Path, fmi_version: int = 2) -> Path:
    """Build the FMI `fmi_version` (2 or 3) FMU of ``script`` into ``build_dir``; returns the .fmu path (a native C
    FMU for the models of `native.NATIVE_MODELS`, else the Python-runtime FMU)."""
    if native.is_native(script.stem):
        return build_native_fmu(script, build_dir, fmi_version)
    model = script.stem
    build_dir.mkdir(parents=True, exist_ok=True)
    dest = build_dir / f"{model}.fmu"
    describe = DESCRIPTIONS[fmi_version]
    with tempfile.TemporaryDirectory(prefix=f"cranebrake_{model}_") as tmp:
        staged = Path(tmp) / "fmu"
        bundle = packaging.stage_bundle(script, staged / "resources", fmi_version)
        slave_class, module = packaging.load_model(bundle, model)
        experiment = dict(DEFAULT_EXPERIMENT)
        experiment.update(getattr(module, "DEFAULT_EXPERIMENT", {}) or {})
        draft = describe(model, slave_class, experiment, guid="")
        guid = packaging.content_guid(draft, packaging.tree_digest(bundle),
                                          *(p.read_bytes() for p in sorted(packaging.RUNTIME_C.glob("*.[ch]"))))
        (staged / "modelDescription.xml").write_bytes(describe(model, slave_class, experiment, guid))
        platform = packaging.PLATFORM_DIRS[fmi_version]
        packaging.compile_binary(model, guid, staged / "binaries" / platform / f"{model}.so", fmi_version)
        with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
            for path in sorted(p for p in staged.rglob("*") if p.is_file()):
                z.write(path, path.relative_to(staged).as_posix())
            for name, data in extra_fmu_files(model).items():
                z.writestr(name, data)
    # documentation/index.html and documentation/licenses/, generated from the variable table
    from ..fmu_docs import add_documentation
    licences = {f"fmi{fmi_version}-headers": packaging.header_licence(fmi_version)}
    add_documentation(dest, module.VARIABLES, experiment, package_version(), type_names=TYPE_NAMES[fmi_version],
                      fmi_version=fmi_version, licences=licences)
    return dest


def build_native_fmu(script: Path, build_dir: Path, fmi_version: int = 2) -> Path:
    """The native C FMU of ``script`` (:mod:`.native`): modelDescription.xml from its VARIABLES (read from a
    staged copy at build time; no Python goes into the FMU), sources/, binaries/ (Linux; Windows with mingw-w64),
    documentation/."""
    model = script.stem
    build_dir.mkdir(parents=True, exist_ok=True)
    dest = build_dir / f"{model}.fmu"
    describe = DESCRIPTIONS[fmi_version]
    with tempfile.TemporaryDirectory(prefix=f"cranebrake_{model}_") as tmp:
        bundle = packaging.stage_bundle(script, Path(tmp) / "table", fmi_version)
        slave_class, module = packaging.load_model(bundle, model)
        experiment = dict(DEFAULT_EXPERIMENT)
        experiment.update(getattr(module, "DEFAULT_EXPERIMENT", {}) or {})
        draft = describe(model, slave_class, experiment, guid="")
        guid = packaging.content_guid(draft, *native.source_texts(model, fmi_version).values())
        staged = Path(tmp) / "fmu"
        staged.mkdir()
        (staged / "modelDescription.xml").write_bytes(describe(model, slave_class, experiment, guid))
        c_files = native.stage_sources(model, fmi_version, guid, module.VARIABLES, slave_class().start_values(),
                                       staged / "sources")
        native.compile_binaries(model, staged, c_files, fmi_version)
        with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
            for path in sorted(p for p in staged.rglob("*") if p.is_file()):
                z.write(path, path.relative_to(staged).as_posix())
    from ..fmu_docs import add_documentation
    licences = {f"fmi{fmi_version}-headers": packaging.header_licence(fmi_version)}
    add_documentation(dest, module.VARIABLES, experiment, package_version(), type_names=TYPE_NAMES[fmi_version],
                      fmi_version=fmi_version, licences=licences)
    return dest


def validate_fmu(fmu: Path) -> list[str]:
    from fmpy.validation import validate_fmu as _validate

    return list(_validate(str(fmu)))


# ------------------------------------------------------------------------- main
def main(argv=None, default_build_dir: Path = Path("build")) -> int:
    """Build (into ``--build-dir``, else `default_build_dir`); a missing tool or a failed step ends in one line on
    stderr and status 2, no traceback."""
    try:
        return _main(argv, default_build_dir)
    except (BuildError, packaging.PackagingError) as exc:
        print(f"build_fmu.py: error: {exc}", file=sys.stderr)
        return 2


def _main(argv, default_build_dir: Path) -> int:
    ap = argparse.ArgumentParser(description="Build the cranebrake FMUs and the CraneBrake SSP.")
    ap.add_argument("--build-dir", type=Path, default=default_build_dir)
    ap.add_argument("--only", action="append", metavar="NAME",
                    help="build only this FMU (script stem); repeatable")
    ap.add_argument("--no-ssp", action="store_true", help="do not pack the SSP")
    ap.add_argument("--no-cross-check", action="store_true",
                    help="do not write the FMI cross-check artefacts (build/cross-check/)")
    ap.add_argument("--fmi", action="append", type=int, choices=sorted(VERSION_DIRS), metavar="VERSION",
                    help="build only this FMI version (2: build dir, 3: build dir/fmi3); repeatable; default: both")
    ap.add_argument("--validate", action="store_true",
                    help="run fmpy validation on every FMU (non-zero exit on problems)")
    args = ap.parse_args(argv)

    build_dir = args.build_dir.resolve()
    status = 0
    for name in FMU_SCRIPTS:
        script = FMU_SRC / name
        if args.only and script.stem not in args.only:
            continue
        if not script.exists():
            print(f"skip {name}: {script} does not exist")
            continue
        for version, folder in VERSION_DIRS.items():
            if args.fmi and version not in args.fmi:
                continue
            fmu = build_fmu(script, build_dir / folder, fmi_version=version)
            print(f"built {fmu}")
            if args.validate:
                problems = validate_fmu(fmu)
                for p in problems:
                    print(f"  {fmu}: {p}")
                if problems:
                    status = 1
    if not args.no_ssp:
        ssp = pack_ssp(build_dir)
        if ssp is not None:
            print(f"packed {ssp}")
    if not args.no_cross_check:
        status = max(status, cross_check_step(build_dir, only=args.only))
    return status


def cross_check_step(build_dir: Path, only=None) -> int:
    """The cross-check step of :func:`main` (needs FMPy; skipped with a message otherwise)."""
    if only:
        print("cross-check not written: --only given (it needs both FMUs from this build)")
        return 0
    try:
        import fmpy  # noqa: F401
    except ImportError:
        print("cross-check not written: fmpy is not installed")
        return 0
    for folder in write_cross_check(build_dir):
        print(f"cross-check {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
