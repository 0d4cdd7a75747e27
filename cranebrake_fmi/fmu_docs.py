"""The documentation an FMU carries: ``documentation/index.html`` and ``documentation/licenses/``.

:func:`documentation_files` returns ``{path inside the FMU: bytes}``; ``build_fmu.py`` adds them to the
zip. Everything is generated: the variable table from the FMU script's ``VARIABLES`` (causality, type,
unit, range, default, meaning), the default experiment from its ``DEFAULT_EXPERIMENT``, the status codes
from ``fmu_src/fmi_status.py`` (the contract docs/importing.md shows too), the licence from ``LICENSE``.
The prose per model (e-stop semantics, timing per master pattern) is in :data:`MODEL_NOTES`.
"""
from __future__ import annotations

import html
import importlib.util
from pathlib import Path
from typing import Mapping

ROOT = Path(__file__).resolve().parents[1]
LICENSE_FILE = ROOT / "LICENSE"
STATUS_MODULE = ROOT / "fmu_src" / "fmi_status.py"
INDEX = "documentation/index.html"
LICENSES = "documentation/licenses/"

#: Host requirements that are *not* bundled in the FMU (resources/requirements.txt), with their licences.
HOST_REQUIREMENTS = (("CPython 3.11 or later", "PSF License"), ("numpy", "BSD 3-Clause"),
                     ("scipy", "BSD 3-Clause"))

_PLANNER = """
<h2>E-stop semantics</h2>
<ul>
<li>Until the e-stop the FMU passes the operator/drive command <code>a_ref</code> through to <code>a_cmd</code>,
clipped to &plusmn;<code>a_max</code>.</li>
<li>The e-stop is requested by the Boolean input <code>e_stop</code>, or from <code>e_stop_time</code> on when that
parameter is &ge; 0 (for masters whose inputs cannot change at run time). It <em>latches</em> at the first
communication point where it is seen: the stop then runs to rest even if <code>e_stop</code> goes false again.</li>
<li>At the latch the planner computes the whole stop once, from the measured <code>v_trolley</code>,
<code>theta</code>, <code>dtheta</code>: full deceleration until the payload's velocity is zero (the payload's
farthest point, <code>safety_limit</code> X), then a shaped input (<code>shaper</code>, <code>n_inputs</code>) that
brings trolley and payload to rest with no residual swing, never beyond X and never above <code>a_max</code>.
The plan is made on the controller cycle (<code>cycle_time</code>, or the communication step size seen at the
e-stop), so that a fixed-step master replays it exactly.</li>
<li><code>braking</code> is true from the latch until the plan ends; <code>stop_time</code> is the predicted time from
the e-stop to rest; <code>residual_swing</code> is the swing amplitude measured after the plan ended.</li>
<li>If no shaped stop meets the limits, the planner tries the other families and as a last resort decelerates at
full capacity until the trolley stands (<code>plan_feasible</code> = false; the swing is then not controlled).</li>
<li>After rest the command is 0; passing <code>a_ref</code> through again needs <code>e_stop</code> to be false.</li>
</ul>
<h2>Timing per master pattern</h2>
<p><code>a_cmd</code> is a direct-feedthrough output: it is computed when it is read, from the inputs set at that
communication point, and must be held by the plant until the next one.</p>
<table>
<tr><th>master</th><th>order at each communication point</th><th>the plan starts</th></tr>
<tr><td>Gauss-Seidel (set inputs, then read)</td><td>plant outputs &rarr; planner inputs &rarr; read
<code>a_cmd</code> &rarr; plant input &rarr; step both</td><td>at the e-stop, from the state measured there</td></tr>
<tr><td>Jacobi (read, then set; e.g. libcosim, FMPy <code>simulate_ssp</code>) with the <code>e_stop</code>
input</td><td>all outputs read, then all inputs set, then step</td><td>one communication step h later, from the
state the planner predicts for that instant (the stop takes h longer and the payload travels v&middot;h farther
than from its e-stop position; X is relative to the trolley where the plan starts)</td></tr>
<tr><td>any master, e-stop scheduled by <code>e_stop_time</code></td><td>as the master does</td><td>at
<code>e_stop_time</code> (rounded up to a communication point)</td></tr>
</table>
<p>With a fixed communication step and the linear plant every pattern stops with no residual swing (to rounding).
A variable step size is allowed; a step longer than the whole remaining stop while braking is refused.</p>
"""

_PLANT = """
<h2>Model</h2>
<p>Trolley (position <code>x_trolley</code>, velocity <code>v_trolley</code>) carrying a payload on a rope of length
<code>L</code>; <code>theta</code> is the rope angle from the vertical, positive when the payload hangs behind the
trolley. Linear model: &theta;'' = (a &minus; g&theta;)/L &minus; c&theta;', payload at x &minus; L&theta;;
nonlinear model (<code>nonlinear</code> = true): &theta;'' = (a cos&theta; &minus; g sin&theta;)/L &minus; c&theta;',
payload at x &minus; L sin&theta;.</p>
<h2>Timing</h2>
<p>The input <code>a_trolley</code> is held constant over each communication step (zero-order hold, the way a drive
applies a cycle's command). The linear model is stepped exactly (matrix exponential), the nonlinear one with DOP853
(rtol 1e-12). The outputs have no direct feedthrough: they are the state at the current communication point, so
the plant may be read before its input is set (no algebraic loop with the planner).</p>
"""

MODEL_NOTES = {"CraneBrakePlanner": _PLANNER, "CranePlant": _PLANT}

_STYLE = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}"
          "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #999;padding:.2em .5em;"
          "vertical-align:top;text-align:left}th{background:#eee}code{background:#f4f4f4}")


def _load_status_module():
    spec = importlib.util.spec_from_file_location("_cranebrake_fmi_status", STATUS_MODULE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _number(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def _range(spec: Mapping) -> str:
    lo, hi = spec.get("min"), spec.get("max")
    if lo is None and hi is None:
        return "-" if spec["type"] == "Boolean" else "any finite value"
    return f"[{'-&infin;' if lo is None else _number(lo)}, {'&infin;' if hi is None else _number(hi)}]"


def variable_rows(table: Mapping[str, Mapping], type_names: Mapping[str, str] | None = None) -> list[tuple[str, ...]]:
    """(name, causality, variability, type, unit, range, default, meaning) per variable, in table order; the
    type as `type_names` maps the table's neutral type (Float64, Int32, Boolean) to the FMU's standard."""
    type_names = type_names or {}
    rows = []
    for name, spec in table.items():
        default = _number(spec["start"]) if "start" in spec else "-"
        rows.append((name, spec["causality"], spec.get("variability", "-"), type_names.get(spec["type"], spec["type"]),
                     spec.get("unit", "-"),
                     _range(spec), default, spec["description"]))
    return rows


def _table(header, rows, raw_columns=()) -> str:
    out = ["<table>", "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"]
    for row in rows:
        cells = [c if i in raw_columns else html.escape(c) for i, c in enumerate(row)]
        out.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def index_html(model: str, description: str, table: Mapping[str, Mapping], experiment: Mapping, version: str,
               type_names: Mapping[str, str] | None = None) -> str:
    """documentation/index.html of one FMU."""
    status = _load_status_module()
    rows = variable_rows(table, type_names)
    step = experiment.get("stepSize")
    inputs = [n for n, s in table.items() if s["causality"] == "input"]
    outputs = [n for n, s in table.items() if s["causality"] == "output"]
    parameters = [n for n, s in table.items() if s["causality"] == "parameter"]
    requirements = ", ".join(name for name, _ in HOST_REQUIREMENTS)
    parts = [
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
        f"<title>{html.escape(model)} {html.escape(version)}</title>", f"<style>{_STYLE}</style>", "</head>", "<body>",
        f"<h1>{html.escape(model)}</h1>",
        f"<p>{html.escape(description)}. FMI 2.0 co-simulation FMU, cranebrake {html.escape(version)}. SI units; "
        "x forward in the direction of travel. Licence: MIT (<a href=\"licenses/LICENSE.txt\">licenses/LICENSE.txt</a>; "
        "what the FMU bundles: <a href=\"licenses/NOTICE.txt\">licenses/NOTICE.txt</a>).</p>",
        "<p>Method: A. Al-Fadhli, K. Alghanim, E. Khorshid, &ldquo;A shaped input emergency braking with safety "
        "limits for crane systems&rdquo;, <i>Archive of Mechanical Engineering</i>, 2025, "
        "doi:10.24425/ame.2025.153739; as implemented and corrected: <code>docs/method.md</code> of the cranebrake "
        "repository.</p>",
        "<h2>Variables</h2>",
        f"<p>Inputs: {', '.join(inputs) or 'none'}. Outputs: {', '.join(outputs)}. Parameters (fixed, set before "
        f"initialization and checked at fmi2ExitInitializationMode): {', '.join(parameters)}.</p>",
        _table(("name", "causality", "variability", "type", "unit", "range", "default", "meaning"), rows,
               raw_columns=(5,)),
        MODEL_NOTES.get(model, ""),
        "<h2>Default experiment</h2>",
        f"<p>Start {_number(float(experiment.get('startTime', 0.0)))} s, stop "
        f"{_number(float(experiment.get('stopTime', 0.0)))} s"
        + (f", communication step size {_number(float(step))} s ({float(step) * 1e3:g} ms). The plan depends on the "
           "step: use a fixed step; the planner plans on it." if step else ".") + "</p>",
        "<h2>Status codes</h2>",
        _table(status.HEADER, status.STATUS_CODES),
        "<ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in status.STATUS_NOTES) + "</ul>",
        "<h2>How to import</h2>",
        "<ul>",
        "<li>The FMU embeds CPython: the host needs " + html.escape(requirements) + " in the Python the FMU runs in "
        "(<code>resources/requirements.txt</code>; not bundled). Binaries: linux64 and win64.</li>",
        "<li>Load it as an FMI 2.0 co-simulation FMU with a fixed communication step, set the parameters before "
        "fmi2ExitInitializationMode, then at every communication point set the inputs, read the outputs and call "
        "fmi2DoStep.</li>",
        "<li>The closed loop: plant <code>v_trolley</code>, <code>theta</code>, <code>dtheta</code> &rarr; planner "
        "inputs of the same names; planner <code>a_cmd</code> &rarr; plant <code>a_trolley</code>. "
        "<code>CraneBrake.ssp</code> wires both FMUs and demonstrates the e-stop with no overrides.</li>",
        "<li>With FMPy: <code>fmpy.simulate_fmu(\"" + html.escape(model) + ".fmu\", step_size=" +
        (_number(float(step)) if step else "0.001") + ", output_interval=" + (_number(float(step)) if step else "0.001")
        + ")</code> (for co-simulation FMPy's communication step is <code>output_interval</code>). The SSP in "
        "libcosim: <code>CosimExecution.from_ssp_file(\"CraneBrake.ssp\")</code> takes the step from the SSP; "
        "FMPy's <code>fmpy.ssp.simulation.simulate_ssp</code> reads neither the SSP's step nor its parameter "
        "bindings: pass <code>step_size</code>, <code>stop_time</code> and a <code>parameter_set</code> "
        "(<code>cranebrake_fmi.fmpy_engine.run_ssp_fmpy</code> does).</li>",
        "</ul>", "</body>", "</html>", ""]
    return "\n".join(parts)


def notice_text(model: str, version: str, bundled: Mapping[str, str]) -> str:
    """documentation/licenses/NOTICE.txt: what the FMU contains, under which licence, and what it does not."""
    lines = [f"{model}.fmu, cranebrake {version}", "",
             "Bundled in this FMU:",
             "  - cranebrake (the planner and plant code, the FMU glue): MIT, see LICENSE.txt"]
    lines += [f"  - {name}: see {license_file_name(name)}" for name in bundled]
    if not bundled:
        lines.append("  (nothing else: all code in this FMU is cranebrake's)")
    lines += ["", "Not bundled (host requirements, installed by the user; resources/requirements.txt):"]
    lines += [f"  - {name}: {lic}" for name, lic in HOST_REQUIREMENTS]
    return "\n".join(lines) + "\n"


def license_file_name(component: str) -> str:
    return f"{component}-LICENSE.txt"


def documentation_files(model: str, description: str, table: Mapping[str, Mapping], experiment: Mapping, *,
                        version: str, bundled: Mapping[str, str] | None = None,
                        type_names: Mapping[str, str] | None = None) -> dict[str, bytes]:
    """{path inside the FMU: bytes}: documentation/index.html, documentation/licenses/LICENSE.txt (ours),
    NOTICE.txt and one <component>-LICENSE.txt per third-party component in `bundled` ({name: licence text})."""
    bundled = dict(bundled or {})
    files = {INDEX: index_html(model, description, table, experiment, version, type_names).encode(),
             LICENSES + "LICENSE.txt": LICENSE_FILE.read_bytes(),
             LICENSES + "NOTICE.txt": notice_text(model, version, bundled).encode()}
    for name, text in bundled.items():
        files[LICENSES + license_file_name(name)] = text.encode()
    return files


def third_party_in(names) -> dict[str, str]:
    """{component: licence text} of the third-party code among the zip entry `names`: today pythonfmu's
    runtime (resources/pythonfmu/ and the binaries compiled from its C++ wrapper)."""
    if not any(n.startswith("resources/pythonfmu/") for n in names):
        return {}
    from importlib.metadata import distribution

    dist = distribution("pythonfmu")
    for candidate in ("licenses/LICENSE", "LICENSE", "LICENSE.txt"):
        text = dist.read_text(candidate)
        if text:
            return {f"pythonfmu-{dist.version}": text}
    raise RuntimeError("the FMU bundles pythonfmu but its licence file was not found in its distribution")


def add_documentation(fmu, table: Mapping[str, Mapping], experiment: Mapping, version: str,
                      type_names: Mapping[str, str] | None = None) -> list[str]:
    """Add documentation/ to a built FMU (zip), from its modelDescription and the script's tables
    (`type_names`: the FMU standard's name of each neutral type)."""
    import zipfile
    from xml.etree import ElementTree as ET

    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
        root = ET.fromstring(z.read("modelDescription.xml"))
    model = root.find("CoSimulation").get("modelIdentifier")
    files = documentation_files(model, root.get("description") or model, table, experiment, version=version,
                                bundled=third_party_in(names), type_names=type_names)
    stale = [n for n in files if n in names]
    if stale:
        raise RuntimeError(f"{fmu} already has {', '.join(stale)}")
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
        for path, data in files.items():
            z.writestr(path, data)
    return list(files)
