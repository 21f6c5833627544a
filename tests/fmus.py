"""FMUs the tests build themselves: a washout damping law for the SMES in C, as an FMI 2.0
and an FMI 3.0 co-simulation FMU (gcc, FMPy's FMI headers), and the same law in Python.

The law, per communication step h, on the input w (fed the frame's P_A)::

    x <- w on the first step; then x <- x + (h / T) (w - x)
    yP = 0,  yQ = K (w - x)

(a washed-out active power: the swing's electrical power oscillation, fed back as reactive
power). Parameters K, T; ``fail_at`` > 0 makes the step at t >= fail_at return an error,
``nan_at`` > 0 makes yQ NaN from then on (the failure tests). A step whose communication
point is not the previous one plus its step size is an error, as FMI has it.
"""

from __future__ import annotations

import math
import os
import subprocess
import uuid
import zipfile
from pathlib import Path
from typing import Any

import fmpy
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from swingloop.bus.scenario import Scenario

HEADERS = Path(fmpy.__file__).parent / "c-code"
VARS = (("K", 0, "parameter", "2.0"), ("T", 1, "parameter", "0.05"),
        ("w_in", 2, "input", "0.0"), ("yP", 3, "output", None), ("yQ", 4, "output", None),
        ("fail_at", 5, "parameter", "0.0"), ("nan_at", 6, "parameter", "0.0"))

BODY = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct { double v[7]; double x, tnext; int started; } Inst;
static const double START[7] = {2.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0};

static void *make(void) {
    Inst *m = calloc(1, sizeof *m);
    if (m) memcpy(m->v, START, sizeof START);
    return m;
}
static void restart(Inst *m)
{ memcpy(m->v, START, sizeof START); m->x = 0; m->tnext = 0; m->started = 0; }
static int set(Inst *m, const unsigned int vr[], size_t n, const double v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] > 6) return 3; m->v[vr[i]] = v[i]; }
    return 0;
}
static int get(Inst *m, const unsigned int vr[], size_t n, double v[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] > 6) return 3; v[i] = m->v[vr[i]]; }
    return 0;
}
static int advance(Inst *m, double t, double h) {
    double *v = m->v, w = v[2];
    if (v[5] > 0 && t >= v[5]) return 3;
    /* strict, as FMI has it: each communication point is the previous one plus its step */
    if (fabs(t - m->tnext) > 1e-9 * (1.0 + fabs(t))) return 3;
    m->tnext = t + h;
    if (!m->started) { m->x = w; m->started = 1; }
    else m->x = m->x + (h / v[1]) * (w - m->x);
    v[3] = 0.0;
    v[4] = (v[6] > 0 && t >= v[6]) ? NAN : v[0] * (w - m->x);
    return 0;
}
"""

FMI2 = BODY + r"""
#include "fmi2Functions.h"
fmi2Component fmi2Instantiate(fmi2String a, fmi2Type b, fmi2String c, fmi2String d,
                              const fmi2CallbackFunctions *e, fmi2Boolean f, fmi2Boolean g)
{ return make(); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real t0,
                               fmi2Boolean d, fmi2Real e) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { restart(c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[]) { return set(c, vr, n, v); }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{ return get(c, vr, n, v); }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean s)
{ return advance(c, t, h); }
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
"""

FMI3 = BODY + r"""
#include "fmi3Functions.h"
fmi3Instance fmi3InstantiateCoSimulation(fmi3String a, fmi3String b, fmi3String c,
    fmi3Boolean d, fmi3Boolean e, fmi3Boolean f, fmi3Boolean g,
    const fmi3ValueReference h[], size_t i, fmi3InstanceEnvironment j,
    fmi3LogMessageCallback k, fmi3IntermediateUpdateCallback l) { return make(); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean a, fmi3Float64 b,
    fmi3Float64 t0, fmi3Boolean d, fmi3Float64 e) { return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { restart(c); return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 v[], size_t nv) { return set(c, vr, n, v); }
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 v[], size_t nv) { return get(c, vr, n, v); }
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean s,
    fmi3Boolean *ev, fmi3Boolean *term, fmi3Boolean *early, fmi3Float64 *last)
{ *ev = 0; *term = 0; *early = 0; *last = t + h; return advance(c, t, h); }
const char *fmi3GetVersion(void) { return fmi3Version; }
"""


def _stubs(cls: Any, source: str) -> str:
    """Every other FMI function FMPy binds when it loads the library: exported, never
    called by swingloop, each returning an error."""
    names = sorted(n for n in dir(cls) if n.startswith(("fmi2", "fmi3")) and n + "(" not in
                   source)
    return "\n".join(f"int {n}(void) {{ return 3; }}" for n in names) + "\n"


def _xml2(guid: str) -> str:
    rows, outs = [], []
    for i, (name, vr, causality, start) in enumerate(VARS, 1):
        if causality == "output":
            rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" causality='
                        '"output" variability="continuous" initial="calculated"><Real/>'
                        "</ScalarVariable>")
            outs.append(f'<Unknown index="{i}"/>')
        else:
            var = "tunable" if causality == "parameter" else "continuous"
            rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" causality='
                        f'"{causality}" variability="{var}"><Real start="{start}"/>'
                        "</ScalarVariable>")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" '
            f'modelName="washout" guid="{guid}" generationTool="swingloop tests">'
            '<CoSimulation modelIdentifier="washout" canHandleVariableCommunicationStepSize='
            f'"true"/><ModelVariables>{"".join(rows)}</ModelVariables><ModelStructure>'
            f'<Outputs>{"".join(outs)}</Outputs></ModelStructure></fmiModelDescription>\n')


def _xml3(guid: str) -> str:
    rows = ['<Float64 name="time" valueReference="7" causality="independent" '
            'variability="continuous"/>']
    outs = []
    for name, vr, causality, start in VARS:
        if causality == "output":
            rows.append(f'<Float64 name="{name}" valueReference="{vr}" causality="output"/>')
            outs.append(f'<Output valueReference="{vr}"/>')
        else:
            var = ' variability="tunable"' if causality == "parameter" else ""
            rows.append(f'<Float64 name="{name}" valueReference="{vr}" causality='
                        f'"{causality}"{var} start="{start}"/>')
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="3.0" '
            f'modelName="washout" instantiationToken="{guid}" generationTool="swingloop '
            'tests"><CoSimulation modelIdentifier="washout" '
            'canHandleVariableCommunicationStepSize="true"/>'
            f'<ModelVariables>{"".join(rows)}</ModelVariables><ModelStructure>'
            f'{"".join(outs)}</ModelStructure></fmiModelDescription>\n')


def build(tmp: Path, version: int) -> Path:
    """The washout FMU for FMI ``version`` (2 or 3) in ``tmp``; its path."""
    src, cls, xml, plat = ((FMI2, FMU2Slave, _xml2, "linux64") if version == 2 else
                           (FMI3, FMU3Slave, _xml3, "x86_64-linux"))
    work = tmp / f"fmi{version}"
    work.mkdir(parents=True, exist_ok=True)
    (work / "washout.c").write_text(src)
    (work / "stubs.c").write_text(_stubs(cls, src))
    lib = work / "washout.so"
    # no fused multiply-add: the FMU's arithmetic is the Python twin's, to the bit
    subprocess.run(["cc", "-shared", "-fPIC", "-O2", "-ffp-contract=off", "-I", str(HEADERS),
                    "-o", str(lib), str(work / "washout.c"), str(work / "stubs.c"), "-lm"],
                   check=True, capture_output=True)
    path = tmp / f"washout{version}.fmu"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", xml("{" + str(uuid.uuid4()) + "}"))
        z.write(lib, f"binaries/{plat}/washout.so")
        z.write(work / "washout.c", "sources/washout.c")
    os.utime(path)
    return path


class WashoutLaw:
    """The same law in Python (the FMU's twin), for the SMES; ``[law.fmu]``'s parameters
    are not read: K and T are the class's (set them to the FMU's)."""

    DEVICES = ("smes",)
    K, T = 2.0, 0.05

    def __init__(self, scenario: Scenario, device: str) -> None:
        self.dt = scenario.sim.control_period

    def initial_state(self) -> tuple[float, bool]:
        return (0.0, False)

    def step(self, state: tuple[float, bool], frame: Any, dt: float
             ) -> tuple[tuple[float, bool], tuple[float, float]]:
        x, started = state
        w = frame.P_A
        x = w if not started else x + (dt / self.T) * (w - x)
        y = self.K * (w - x)
        assert math.isfinite(y)
        return (x, True), (0.0, y)
