"""The FMU build: the cranebrake FMUs and the CraneBrake SSP, from the package data of ``cranebrake_fmi``
(``fmu_src/``, ``ssp/``) and the installed ``cranebrake`` library, so an installed package builds them too
(``cranebrake cosim --build`` does, and ``cranebrake sweep`` when its build folder lacks them).
``build_fmu.py`` at the checkout's root is the command line (:func:`cranebrake_fmi.fmu_build.build.main`).

For every script in ``build.FMU_SCRIPTS`` that exists:

1. the bundle ``resources/cranebrake_fmu/``: the glue script, the runtime (``fmu_src/fmi2_runtime.py``,
   ``fmu_src/fmi_table.py``), ``fmu_src/bundle_init.py`` as ``__init__.py`` and the modules of the
   ``cranebrake`` package the glue imports (relative imports), so the FMU runs on hosts that have
   numpy/scipy but not cranebrake; plus ``resources/requirements.txt`` (:mod:`.packaging`,
   :func:`.build.extra_fmu_files`);
2. ``modelDescription.xml`` written from the script's module-level ``VARIABLES`` table and optional
   ``DEFAULT_EXPERIMENT`` dict (:mod:`.description`); the GUID is a hash of the description and the code;
3. ``binaries/linux64/<Model>.so`` compiled from ``fmu_src/runtime/*.c`` with the system C compiler;
4. ``documentation/`` (:mod:`cranebrake_fmi.fmu_docs`).

Then ``ssp/SystemStructure.ssd`` + the FMUs it references are packed into ``<build>/CraneBrake.ssp``
(skipped, with a message, while an FMU is missing); the SSD is validated against the SSP 1.0 schema shipped
with FMPy and its connectors are cross-checked against the FMUs' model descriptions (:mod:`.ssp`).

The models of ``native.NATIVE_MODELS`` (CranePlant, EStopSchedule) are native C FMUs instead (:mod:`.native`): the
script's VARIABLES give modelDescription.xml and a generated C variable table; no bundle, no Python in the FMU;
``sources/`` plus binaries for x86_64 Linux and (with mingw-w64) Windows.

Every FMU is built twice from the same table and bundle: FMI 2.0 into ``<build>/`` and FMI 3.0 into
``<build>/fmi3/`` (``fmu_src/runtime/fmi3_python.c``).

Finally (unless ``--no-cross-check`` or ``--only``) the FMI cross-check artefacts are written to
``<build>/cross-check/<Model>/`` and ``<build>/fmi3/cross-check/<Model>/`` (:mod:`.cross_check`).

FMU script contract (see ``fmu_src/CranePlant.py``): one ``fmi_table.TableSlave`` subclass named
like the file (the class name is the model identifier), importing the library relatively
(``from .cranebrake.plant import ...``), ``VARIABLES`` = ``{name: {type, causality, variability,
[initial], [start], [unit], [min], [max], description}}``.
"""
