"""The documentation an FMU carries: ``documentation/index.html`` and ``documentation/licenses/``.

:func:`documentation_files` returns ``{path inside the FMU: bytes}``; ``build_fmu.py`` adds them to the
zip. Everything is generated: the variable table from the FMU script's ``VARIABLES`` (grouped by
causality; value reference, type, unit, range, default, meaning), the default experiment from its ``DEFAULT_EXPERIMENT``, the status codes
from :mod:`cranebrake_fmi.fmi_status` (the contract docs/importing.md shows too), the licence from the
distribution's ``LICENSE``, "Where it runs" from the bundle's requirements (``fmu_src/bundle_init.py``, read,
not imported), the runtime's minimum Python (``fmu_src/runtime/python_loader.c``) and the glibc symbol versions
of the FMU's own binary. The prose per model (e-stop semantics, what each master order does) is in
:data:`MODEL_NOTES`; the closed-loop FMPy example is :func:`cranebrake_fmi.fmu_example.closed_loop_example`.
"""
from __future__ import annotations

import ast
import html
import re
from typing import Mapping

from . import fmi_status
from .fmu_build.sources import FMU_SRC, license_bytes
from .fmu_example import closed_loop_example

BUNDLE_INIT = FMU_SRC / "bundle_init.py"          # REQUIREMENTS: what the bundle checks at load
PYTHON_LOADER = FMU_SRC / "runtime" / "python_loader.c"   # MIN_MAJOR, MIN_MINOR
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
communication point t<sub>k</sub>, and must be held by the plant over [t<sub>k</sub>, t<sub>k</sub> + h). What the
three orders a master may use do to the stop, measured with the FMUs of this build (<code>L</code> 0.5 m,
<code>v0</code> 0.27 m/s, <code>a_max</code> 0.9 m/s&sup2;, h = 1 ms, e-stop t<sub>e</sub> = 1 s; X = 0.0960 m;
&ldquo;past&rdquo; is the payload's farthest point beyond the trolley's position at t<sub>e</sub>; swing: an
initial swing of 0.05 rad, or the trolley accelerating at 0.3 m/s&sup2; until t<sub>e</sub>):</p>
<table>
<tr><th>order at each t<sub>k</sub></th><th>e-stop by the <code>e_stop</code> input</th><th>e-stop by
<code>e_stop_time</code></th></tr>
<tr><td><b>Gauss-Seidel, plant first</b> (the contract; <code>cranebrake_fmi.cosim</code>, the example below):
plant outputs &rarr; planner inputs &rarr; read <code>a_cmd</code> &rarr; plant <code>a_trolley</code> &rarr; step
both</td><td>brakes at t<sub>e</sub>, planned from the state measured there; <code>stop_time</code> 1.580 s, at
rest 1.580 s after t<sub>e</sub>; 0.0960 m past = X; with swing at rest too (residual swing &le; 3e-14 rad)</td>
<td>the same</td></tr>
<tr><td><b>Jacobi</b> (e.g. libcosim, FMPy <code>simulate_ssp</code>): read every output, then set every input,
then step both</td><td>one step late: <code>a_cmd</code> at t<sub>e</sub> is read before <code>e_stop</code> is
set, the e-stop latches in the step and the plan starts at t<sub>e</sub> + h from the state the planner predicts
there; <code>stop_time</code> 1.581 s, at rest 1.581 s after t<sub>e</sub>; 0.0963 m past: X + v&middot;h (X is
relative to the trolley where the plan starts); with swing at rest too</td><td>brakes at t<sub>e</sub> (the getter
sees the scheduled e-stop), but plans from the inputs set at t<sub>e</sub> &minus; h, taken as the state at
t<sub>e</sub> (one step stale): exact in cruise (1.580 s, X); with swing at the e-stop it does not end at rest
(residual swing 2.2e-4 rad for the 0.05 rad swing; the trolley still moves at 3e-4 m/s when it accelerated
before)</td></tr>
<tr><td><b>planner first</b> (sequential, the planner stepped first): plant outputs &rarr; planner inputs &rarr;
step the planner &rarr; read <code>a_cmd</code> &rarr; plant <code>a_trolley</code> &rarr; step the plant. The
<code>a_cmd</code> read after the planner's step is its command for t<sub>k</sub> + h; the plant holds it over
[t<sub>k</sub>, t<sub>k</sub> + h): the whole command stream is applied one step early</td><td>the planner sees
what a Jacobi master shows it (plan for t<sub>e</sub> + h, <code>stop_time</code> 1.581 s) and the plant brakes at
t<sub>e</sub>: at rest 1.580 s after t<sub>e</sub>, 0.0960 m past = X. With swing at the e-stop the plan, made for
the state predicted at t<sub>e</sub> + h, is applied from the state at t<sub>e</sub>: a residual swing of
2A&middot;sin(&omega;h/2) &asymp; A&omega;h (2.2e-4 rad for A = 0.05 rad), and the trolley keeps the velocity
difference &minus;a&middot;h of the command a before the e-stop (&minus;3e-4 m/s for 0.3 m/s&sup2;); the payload
stays within X</td><td>the getter after the step to t<sub>e</sub> sees the scheduled e-stop with the inputs of
t<sub>e</sub> &minus; h (one step stale) and the plant brakes from t<sub>e</sub> &minus; h (0.999 s), before the
e-stop time; the two cancel: at rest, with swing too; <code>stop_time</code> 1.580 s, at rest 1.579 s after
t<sub>e</sub> (1.580 s after its first braking command); 0.0957 m past, X &minus; v&middot;h (it starts braking
v&middot;h further back)</td></tr>
</table>
<p>The 1 ms differences between <code>stop_time</code> and the measured rest are the master's: the planner counts
on its own clock (the communication point of each call), which is right for every master that holds the
<code>a_cmd</code> read at t<sub>k</sub> over [t<sub>k</sub>, t<sub>k</sub> + h); the planner-first order applies
each command one step before the time it was made for. Use the plant-first order; with a Jacobi master prefer the
<code>e_stop</code> input when the payload may swing at the e-stop (one step late, but at rest).</p>
<p>With a fixed communication step and the linear plant, the plant-first and Jacobi orders stop with no residual
swing (to rounding). A variable step size is allowed; a step longer than the whole remaining stop while braking is
refused.</p>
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


def python_requirements() -> tuple[str, ...]:
    """The packages the FMU needs in its Python, as its bundle checks them ("numpy>=1.26", ...): the literal
    ``REQUIREMENTS`` of fmu_src/bundle_init.py."""
    for node in ast.parse(BUNDLE_INIT.read_text(), str(BUNDLE_INIT)).body:
        if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] == ["REQUIREMENTS"]:
            return tuple(ast.literal_eval(node.value))
    raise ValueError(f"{BUNDLE_INIT}: no REQUIREMENTS = (...) literal")


def minimum_python() -> str:
    """The oldest Python the FMU runtime accepts ("3.11"), from fmu_src/runtime/python_loader.c."""
    text = PYTHON_LOADER.read_text()
    major, minor = (re.search(rf"#define {n} (\d+)", text).group(1) for n in ("MIN_MAJOR", "MIN_MINOR"))
    return f"{major}.{minor}"


def required_glibc(binary: bytes) -> str | None:
    """The newest glibc symbol version an ELF binary needs ("2.34"), None if it names none."""
    versions = {tuple(map(int, m)) for m in re.findall(rb"GLIBC_(\d+)\.(\d+)", binary)}
    return ".".join(map(str, max(versions))) if versions else None


#: glibc of common Linux distributions (their release notes), for the platform paragraph
DISTRIBUTION_GLIBC = (("RHEL 8", "2.28"), ("Ubuntu 20.04", "2.31"), ("RHEL 9", "2.34"),
                      ("Ubuntu 22.04", "2.35"), ("Debian 12", "2.36"))


def _native_platform_section(model: str, fmi_version: int, glibc: str | None) -> str:
    """Where a native (C) FMU runs: its binaries and how to compile its sources/ elsewhere."""
    linux, windows = ("linux64", "win64") if fmi_version == 2 else ("x86_64-linux", "x86_64-windows")
    m = html.escape(model)
    build = " and <code>sources/buildDescription.xml</code>" if fmi_version == 3 else ""
    return f"""
<h2>Where it runs</h2>
<p>A native C FMU: nothing to install, no Python, no threads, no allocation after instantiation; the resource
location is not read.</p>
<ul>
<li>Linux x86-64: <code>binaries/{linux}/{m}.so</code>, needing only libc and libm
(glibc {html.escape(glibc or "2.2.5")} or later: RHEL 8, Ubuntu 20.04, Debian 11 and newer).</li>
<li>Windows x86-64: <code>binaries/{windows}/{m}.dll</code> (mingw-w64; imports only KERNEL32.dll and
msvcrt.dll), when the FMU was built with the cross compiler.</li>
<li>Anything else (macOS, ARM, a real-time target): compile <code>sources/</code>{build} alone, e.g.
<code>cc -shared -fPIC -O2 -ffp-contract=off -o {m}.so sources/*.c -lm</code>, and put the library under
<code>binaries/&lt;platform&gt;/</code>.</li>
</ul>"""


def _platform_section(model: str, fmi_version: int, glibc: str | None) -> str:
    """Where the FMU runs and the Python it needs: enough to load it in any host."""
    platform = "linux64" if fmi_version == 2 else "x86_64-linux"
    needs = " and ".join(python_requirements())
    pip = " ".join(f"'{r}'" for r in python_requirements())
    least = minimum_python()
    if glibc:
        key = tuple(map(int, glibc.split(".")))
        ok = [d for d, v in DISTRIBUTION_GLIBC if tuple(map(int, v.split("."))) >= key]
        too_old = [f"{d} ({v})" for d, v in DISTRIBUTION_GLIBC if tuple(map(int, v.split("."))) < key]
        libc = (f"glibc {glibc} or later (the newest symbol version the binary needs), e.g. {', '.join(ok)}"
                + (f"; not {', '.join(too_old)}, whose loader refuses the binary" if too_old else "")
                + ". For an older system build the FMU there (<code>build_fmu.py</code> compiles against "
                "the system's glibc; not tested)")
    else:
        libc = "the glibc the binary was linked against (<code>objdump -T</code> lists its symbol versions)"
    thread = ("" if model != "CraneBrakePlanner" else
              "<h3>The planning thread</h3><p>In every host the planner starts one daemon thread in the host "
              "process (<code>cranebrake-planner</code>, at initialization) and plans the shaping stage there while "
              "the trolley brakes; the commands are the same as without it. <code>" + f"fmi{fmi_version}" +
              "Terminate</code>, <code>" + f"fmi{fmi_version}" + "FreeInstance</code> and <code>" +
              f"fmi{fmi_version}" + "Reset</code> cancel a plan still in the making and return when the thread "
              "has let go of it; the last instance to go stops the thread, and a native host that exits without "
              "freeing is safe too. <code>CRANEBRAKE_PLAN_IN_BACKGROUND=0</code> in the environment: no thread, "
              "the e-stop step makes the plan. Details: <code>docs/realtime.md</code>.</p>")
    return f"""
<h2>Where it runs</h2>
<ul>
<li>Linux x86-64 only (<code>binaries/{platform}/{html.escape(model)}.so</code>), with {libc}.</li>
<li>The binary embeds CPython {least} or later, built as a shared library (a <code>libpython3.x.so</code>: Debian's
and Ubuntu's <code>python3</code> with their <code>libpython3.x</code> package, which a bare <code>python3</code> does
not install; conda; pyenv with <code>PYTHON_CONFIGURE_OPTS=--enable-shared</code>), with
{html.escape(needs)} (not bundled; the rest of the Python code is, in <code>resources/cranebrake_fmu/</code>). The
binary is not linked against libpython.</li>
</ul>
<h3>Which Python it runs in</h3>
<table>
<tr><th>host</th><th>the Python</th><th>what to do</th></tr>
<tr><td>a Python process (FMPy, libcosimpy, OMSimulator's Python API, MATLAB with an in-process
<code>pyenv</code>)</td><td>the host's own interpreter (it too must be CPython {least} or later)</td><td>install the packages
into the host's Python: <code>PYTHON -m pip install {html.escape(pip)}</code>, or run the host from a venv that has
them; <code>CRANEBRAKE_FMU_PYTHON</code> has no effect</td></tr>
<tr><td>a native process (a C host, Simulink, Dymola, OMSimulator, libcosim's <code>cosim</code>)</td><td>the
executable named by <code>CRANEBRAKE_FMU_PYTHON</code> (a path; a name without <code>/</code> is looked up on
<code>PATH</code>), else the first <code>python3</code> on <code>PATH</code> (<code>/usr/bin:/bin</code> when
<code>PATH</code> is unset)</td><td>make a venv with the packages and name its python in
<code>CRANEBRAKE_FMU_PYTHON</code> before starting the host (below)</td></tr>
</table>
<p>In a native host the FMU runs that executable once, at the first instantiation in the process (a child
process, no shell), for its version, its libpython, <code>sys.prefix</code> and <code>sys.path</code> (so a venv's
site-packages is used), loads that libpython into the process and starts it without signal handlers; the
interpreter then stays for the life of the process and serves every later instance of any of our FMUs. No
<code>LD_PRELOAD</code>, <code>PYTHONHOME</code> or <code>PYTHONPATH</code> is needed. A venv that works, made
from a Python as above (on Debian 12 pip into the system Python is refused, PEP 668, and its <code>python3-numpy</code> /
<code>python3-scipy</code> are older than required):</p>
<pre>
python3 -m venv $HOME/cranebrake-fmu        # Debian/Ubuntu: apt install python3-venv first
$HOME/cranebrake-fmu/bin/python -m pip install {html.escape(pip)}
export CRANEBRAKE_FMU_PYTHON=$HOME/cranebrake-fmu/bin/python   # then start the native host
</pre>
<p>When the Python is wrong, <code>fmi{fmi_version}Instantiate</code> returns NULL and says why, and what to do in
that host, through the logger callback and on stderr.</p>
{thread}"""


def _number(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def _range(spec: Mapping) -> str:
    """The declared [min, max] as an interval; an infinite end is open: "(-&infin;, 1000]"."""
    lo, hi = spec.get("min"), spec.get("max")
    if lo is None and hi is None:
        return "-" if spec["type"] == "Boolean" else "any finite value"
    return (f"{'(-&infin;' if lo is None else '[' + _number(lo)}, "
            f"{'&infin;)' if hi is None else _number(hi) + ']'}")


def _inline(text: str) -> str:
    """`text` as HTML: escaped, Markdown's `inline code` as <code>."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))


#: the variables table's order: by causality (each group in value-reference order)
CAUSALITY_ORDER = ("parameter", "input", "output", "local", "independent")


def variable_rows(table: Mapping[str, Mapping], type_names: Mapping[str, str] | None = None) -> list[tuple[str, ...]]:
    """(name, value reference, causality, variability, type, unit, range, default, meaning) per variable,
    grouped by causality (CAUSALITY_ORDER), the value reference its index in the table; the type as
    `type_names` maps the table's neutral type (Float64, Int32, Boolean) to the FMU's standard."""
    type_names = type_names or {}
    rows = []
    for vr, (name, spec) in enumerate(table.items()):
        default = _number(spec["start"]) if "start" in spec else "-"
        rows.append((name, str(vr), spec["causality"], spec.get("variability", "-"),
                     type_names.get(spec["type"], spec["type"]), spec.get("unit", "-"),
                     _range(spec), default, spec["description"]))
    return sorted(rows, key=lambda row: CAUSALITY_ORDER.index(row[2]))


def _table(header, rows, raw_columns=()) -> str:
    out = ["<table>", "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"]
    for row in rows:
        cells = [c if i in raw_columns else _inline(c) for i, c in enumerate(row)]
        out.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def index_html(model: str, description: str, table: Mapping[str, Mapping], experiment: Mapping, version: str,
               type_names: Mapping[str, str] | None = None, fmi_version: int = 2, glibc: str | None = None,
               native: bool = False) -> str:
    """documentation/index.html of one FMU (of FMI version `fmi_version`: 2 or 3; `glibc`: the newest glibc
    version its binary needs; `native`: a C FMU, no Python)."""
    rows = variable_rows(table, type_names)
    fmi = f"fmi{fmi_version}"
    step = experiment.get("stepSize")
    inputs = [n for n, s in table.items() if s["causality"] == "input"]
    outputs = [n for n, s in table.items() if s["causality"] == "output"]
    parameters = [n for n, s in table.items() if s["causality"] == "parameter"]
    requirements = ("nothing (a native C FMU)" if native else
                    f"CPython {minimum_python()} or later with " + " and ".join(python_requirements()))
    parts = [
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
        f"<title>{html.escape(model)} {html.escape(version)}</title>", f"<style>{_STYLE}</style>", "</head>", "<body>",
        f"<h1>{html.escape(model)}</h1>",
        f"<p>{_inline(description)}. FMI {fmi_version}.0 co-simulation FMU, cranebrake {html.escape(version)}. SI units; "
        "x forward in the direction of travel. Licence: MIT (<a href=\"licenses/LICENSE.txt\">licenses/LICENSE.txt</a>; "
        "what the FMU bundles: <a href=\"licenses/NOTICE.txt\">licenses/NOTICE.txt</a>).</p>",
        "<p>Method: A. Al-Fadhli, K. Alghanim, E. Khorshid, &ldquo;A shaped input emergency braking with safety "
        "limits for crane systems&rdquo;, <i>Archive of Mechanical Engineering</i>, 2025, "
        "doi:10.24425/ame.2025.153739; as implemented and corrected: <code>docs/method.md</code> of the cranebrake "
        "repository.</p>",
        "<h2>Variables</h2>",
        f"<p>Parameters (fixed, set before initialization and checked at {fmi}ExitInitializationMode): "
        f"{', '.join(parameters)}. Inputs: {', '.join(inputs) or 'none'}. Outputs: {', '.join(outputs)}. The table "
        "is grouped so; the value reference is the one of modelDescription.xml.</p>"
        + (f"<p>The independent variable <code>time</code> (Float64, s, value reference {len(table)}: after the "
           "table's) is the one FMI 3.0 requires: read-only, the last successful communication point.</p>"
           if fmi_version == 3 else ""),
        _table(("name", "value reference", "causality", "variability", "type", "unit", "range", "default",
                "meaning"), rows, raw_columns=(6,)),
        MODEL_NOTES.get(model, ""),
        "<h2>Default experiment</h2>",
        f"<p>Start {_number(float(experiment.get('startTime', 0.0)))} s, stop "
        f"{_number(float(experiment.get('stopTime', 0.0)))} s"
        + (f", communication step size {_number(float(step))} s ({float(step) * 1e3:g} ms). The plan depends on the "
           "step: use a fixed step; the planner plans on it." if step else ".") + "</p>",
        "<h2>Status codes</h2>",
        _table(fmi_status.HEADER, fmi_status.status_codes(fmi_version)),
        "<ul>" + "".join(f"<li>{_inline(n)}</li>" for n in fmi_status.status_notes(fmi_version)) + "</ul>",
        (_native_platform_section if native else _platform_section)(model, fmi_version, glibc),
        "<h2>How to import</h2>",
        "<ul>",
        "<li>What the host needs (above): " + html.escape(requirements) + ".</li>",
        f"<li>Load it as an FMI {fmi_version}.0 co-simulation FMU with a fixed communication step, set the parameters "
        f"before {fmi}ExitInitializationMode, then at every communication point set the inputs, read the outputs and "
        f"call {fmi}DoStep.</li>",
        "<li>The closed loop: plant <code>v_trolley</code>, <code>theta</code>, <code>dtheta</code> &rarr; planner "
        "inputs of the same names; planner <code>a_cmd</code> &rarr; plant <code>a_trolley</code>. "
        "<code>CraneBrake.ssp</code> wires both FMUs" + (" (its FMI 2.0 variants)" if fmi_version != 2 else "")
        + " and demonstrates the e-stop with no overrides.</li>",
        "<li>With FMPy, one FMU alone: <code>fmpy.simulate_fmu(\"" + html.escape(model) + ".fmu\", output_interval=" +
        (_number(float(step)) if step else "0.001") + ", input=...)</code> (for co-simulation FMPy's communication "
        "step is <code>output_interval</code>, not <code>step_size</code>). The planner alone has nothing to brake: "
        "its inputs are the plant's state, so run the closed loop (below). The SSP in libcosim: "
        "<code>CosimExecution.from_ssp_file(\"CraneBrake.ssp\")</code> takes the step from the SSP; "
        "FMPy's <code>fmpy.ssp.simulation.simulate_ssp</code> reads neither the SSP's step nor its parameter "
        "bindings: pass <code>step_size</code> and <code>stop_time</code> (the FMUs' start values are the "
        "bindings, and the SSP's e-stop schedule component makes the e-stop), and a <code>parameter_set</code> "
        "for other values (<code>cranebrake_fmi.fmpy_engine.run_ssp_fmpy</code> passes the bindings). "
        "OMSimulator: <code>OMSimulator CraneBrake.ssp --stopTime=3.58</code>.</li>",
        "</ul>",
        f"<h3>The closed loop with FMPy (FMI {fmi_version}.0)</h3>",
        "<p>Both FMUs, the plant-first order, an e-stop at 1 s; it prints "
        "<code>a_cmd 0 m/s2 at t = 0.999 s, -0.9 m/s2 from t = 1.000 s; at rest at 2.580 s (stop_time 1.580 s "
        "after the e-stop)</code> and how far the payload went against X:</p>",
        f'<pre><code class="language-python">{html.escape(closed_loop_example(fmi_version))}</code></pre>',
        "</body>", "</html>", ""]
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
                        type_names: Mapping[str, str] | None = None, fmi_version: int = 2,
                        glibc: str | None = None, native: bool = False) -> dict[str, bytes]:
    """{path inside the FMU: bytes}: documentation/index.html, documentation/licenses/LICENSE.txt (ours),
    NOTICE.txt and one <component>-LICENSE.txt per third-party component in `bundled` ({name: licence text})."""
    bundled = dict(bundled or {})
    files = {INDEX: index_html(model, description, table, experiment, version, type_names, fmi_version,
                               glibc, native).encode(),
             LICENSES + "LICENSE.txt": license_bytes(),
             LICENSES + "NOTICE.txt": notice_text(model, version, bundled).encode()}
    for name, text in bundled.items():
        files[LICENSES + license_file_name(name)] = text.encode()
    return files


def add_documentation(fmu, table: Mapping[str, Mapping], experiment: Mapping, version: str,
                      type_names: Mapping[str, str] | None = None, fmi_version: int = 2,
                      licences: Mapping[str, str] | None = None) -> list[str]:
    """Add documentation/ to a built FMU (zip), from its modelDescription and the script's tables
    (`type_names`: the FMU standard's name of each neutral type; `licences`: {component: licence text} of
    the third-party code built into the FMU: the FMI headers its binary is compiled with)."""
    import zipfile
    from xml.etree import ElementTree as ET

    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
        root = ET.fromstring(z.read("modelDescription.xml"))
        binaries = [z.read(n) for n in names if n.startswith("binaries/") and n.endswith(".so")]
    model = root.find("CoSimulation").get("modelIdentifier")
    glibc = max((v for v in map(required_glibc, binaries) if v), key=lambda v: tuple(map(int, v.split("."))),
                default=None)
    files = documentation_files(model, root.get("description") or model, table, experiment, version=version,
                                bundled=dict(licences or {}), type_names=type_names,
                                fmi_version=fmi_version, glibc=glibc,
                                native="sources/fmu_native.c" in names)
    stale = [n for n in files if n in names]
    if stale:
        raise RuntimeError(f"{fmu} already has {', '.join(stale)}")
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
        for path, data in files.items():
            z.writestr(path, data)
    return list(files)
