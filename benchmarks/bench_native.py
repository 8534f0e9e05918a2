"""Cost per macro step of the systems that run natively: native FMUs against pythonfmu FMUs, in our master, side
by side in one run, and the native floor.

    python benchmarks/bench_native.py [--fmus DIR] [--native DIR] [--systems NAME ...] [--steps N]
                                      [--native-steps N] [--repeats R]

Both variants of a system are the same archive (auv_cosim.builder.native.build_native: the same SSD, the FMU
files replaced), run by auv_cosim.master.simulate, one child process per system and variant, which runs it
once to warm up and then --repeats times over T/5 and over T, alternately; the cost per step is
(wall(T) - wall(T/5)) / (steps(T) - steps(T/5)) with each wall the fastest of its runs, which removes
loading, extraction and initialisation. T = --steps macro steps (--native-steps for the native variant,
longer, so that the difference stays well above the noise of a shared machine). The floor is the sum over the system's native FMUs of what one
setReal(inputs) + doStep + getReal(outputs) costs in a tight C loop (a small C program compiled here,
loading the FMU's binary alone, with the system's parameters), and of doStep alone in that loop.

Targets: pythonfmu / native >= 20; ours(native) / floor <= 1.5.
"""
import argparse
import io
import json
import time
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))


DEFAULT_SYSTEMS = ("benchmark-fast-sta", "benchmark-slow-ude", "auv-slow-sta", "auv-fast2-lqi", "auv-fast2-sta-fins",
                   "npsauv-beam-sta")

LOOP_SOURCE = r"""
/* The floor of one native FMU: N x (setReal(inputs) + doStep + getReal(outputs)) and N x doStep, timed. */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String i, fmi2Status s, fmi2String c, fmi2String m, ...)
{
    va_list a; va_start(a, m); vfprintf(stderr, m, a); va_end(a); fputc('\n', stderr);
}

static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(library, #name)

int main(int argc, char **argv)
{
    /* library guid steps h n_inputs vr... n_outputs vr... then parameters t:vr=value */
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2GetReal); LOAD(fmi2DoStep);
    LOAD(fmi2SetInteger); LOAD(fmi2SetBoolean); LOAD(fmi2SetString);
    long steps = atol(argv[3]); double h = atof(argv[4]);
    int at = 5, n_in = atoi(argv[at++]);
    fmi2ValueReference in[64], out[64]; double in_values[64] = {0}, out_values[64];
    for (int i = 0; i < n_in; i++) in[i] = (fmi2ValueReference)atol(argv[at++]);
    int n_out = atoi(argv[at++]);
    for (int i = 0; i < n_out; i++) out[i] = (fmi2ValueReference)atol(argv[at++]);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("floor", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c) return 1;
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    for (; at < argc; at++) {
        char type = argv[at][0]; fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[at] + 2, NULL, 10);
        const char *value = strchr(argv[at], '=') + 1;
        if (type == 'r') { double v = atof(value); fmi2SetReal(c, &vr, 1, &v); }
        else if (type == 'i') { fmi2Integer v = atoi(value); fmi2SetInteger(c, &vr, 1, &v); }
        else if (type == 'b') { fmi2Boolean v = atoi(value); fmi2SetBoolean(c, &vr, 1, &v); }
        else { fmi2String v = value; fmi2SetString(c, &vr, 1, &v); }
    }
    if (fmi2ExitInitializationMode(c) != fmi2OK) return 1;
    double began = now();
    for (long n = 0; n < steps; n++) {
        fmi2SetReal(c, in, n_in, in_values);
        if (fmi2DoStep(c, n * h, h, fmi2True) != fmi2OK) return 1;
        fmi2GetReal(c, out, n_out, out_values);
    }
    double full = (now() - began) / steps;
    began = now();
    for (long n = steps; n < 2 * steps; n++)
        if (fmi2DoStep(c, n * h, h, fmi2True) != fmi2OK) return 1;
    printf("%.6g %.6g\n", full * 1e6, (now() - began) / steps * 1e6);
    return 0;
}
"""


def child(path, steps, step, repeats):
    """In this process: print the JSON {"cost": us per macro step} of simulate() on the archive at path."""
    from auv_cosim.master import simulate

    simulate(path, stop_time=steps / 5 * step, step=step)  # warm-up: libraries loaded, caches filled
    walls = {5: [], 1: []}
    for _ in range(repeats):
        for fraction in (5, 1):
            began = time.perf_counter()
            simulate(path, stop_time=round(steps / fraction) * step, step=step)
            walls[fraction].append(time.perf_counter() - began)
    cost = (min(walls[1]) - min(walls[5])) / (steps - round(steps / 5))
    print(json.dumps({"cost": cost * 1e6}))


def measure(path, steps, step, repeats):
    """us per macro step of our master on the archive at path (a child process), or raise with its error."""
    command = [sys.executable, __file__, "--child", str(path), str(steps), repr(step), str(repeats)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=3600)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if not lines:
        raise RuntimeError(f"{Path(path).name}: exit {done.returncode}: {' | '.join(done.stderr.splitlines()[-3:])}")
    return json.loads(lines[-1])["cost"]


def compile_loop(folder):
    """The floor program, compiled with the native FMUs' own FMI headers."""
    import fmpy

    compiler = shutil.which("gcc") or shutil.which("cc")
    source = Path(folder) / "floor_loop.c"
    source.write_text(LOOP_SOURCE)
    program = Path(folder) / "floor_loop"
    subprocess.run([compiler, "-std=c99", "-O2", "-I", str(Path(fmpy.__file__).parent / "c-code"), "-o",
                    str(program), str(source), "-ldl"], check=True, capture_output=True, text=True)
    return program


def floor(program, ssp, steps, step, folder):
    """{component: (us per set+doStep+get, us per doStep)} of the native FMUs of ssp in the C loop."""
    from fmpy import read_model_description

    from auv_cosim.ssp_format.reader import read_ssp

    structure = read_ssp(ssp)
    costs = {}
    with zipfile.ZipFile(ssp) as archive:
        for component in structure.components:
            target = Path(folder) / component.name
            zipfile.ZipFile(io.BytesIO(archive.read(component.source))).extractall(target)
            md = read_model_description(str(target))
            variables = {v.name: v for v in md.modelVariables}
            inputs = [str(variables[c.end_connector].valueReference) for c in structure.connections
                      if c.end_element == component.name]
            outputs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"]
            kinds = {"Real": "r", "Integer": "i", "Boolean": "b", "String": "s"}
            parameters = []
            for p in component.parameters:
                kind = kinds[variables[p.name].type]
                text = repr(float(p.value)) if kind == "r" else str(int(p.value)) if kind in "ib" else str(p.value)
                parameters.append(f"{kind}:{variables[p.name].valueReference}={text}")
            library = target / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
            command = [str(program), str(library), md.guid, str(steps), repr(step), str(len(inputs)), *inputs,
                       str(len(outputs)), *outputs, *parameters]
            done = subprocess.run(command, capture_output=True, text=True, check=True)
            full, do_step = (float(v) for v in done.stdout.split())
            costs[component.name] = (full, do_step)
    return costs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fmus", type=Path, default=ROOT / "fmus", help="folder of the pythonfmu .ssp archives")
    parser.add_argument("--native", type=Path, help="folder of the native .ssp archives (default: FMUS/native)")
    parser.add_argument("--systems", nargs="+", default=list(DEFAULT_SYSTEMS),
                        help=f"default: {' '.join(DEFAULT_SYSTEMS)}")
    parser.add_argument("--steps", type=int, default=40000, help="macro steps of a pythonfmu run (default 40000)")
    parser.add_argument("--native-steps", type=int, default=200000,
                        help="macro steps of a native run (default 200000)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per horizon; the fastest counts (default 3)")
    args = parser.parse_args(argv)
    native_dir = args.native or args.fmus / "native"
    systems = args.systems
    from auv_cosim.ssp_format.reader import read_ssp

    with tempfile.TemporaryDirectory() as folder:
        program = compile_loop(folder)
        print(f"{'system':24s} {'pythonfmu':>10s} {'native':>8s} {'ratio':>7s} {'floor':>7s} {'doStep':>7s} "
              f"{'native/floor':>13s}   (us per macro step; floor: set+doStep+get in a C loop, doStep alone)")
        for name in systems:
            native_path, python_path = native_dir / f"{name}.ssp", args.fmus / f"{name}.ssp"
            step = read_ssp(native_path).step_size
            try:
                python_cost = measure(python_path, args.steps, step, args.repeats)
                native_cost = measure(native_path, args.native_steps, step, args.repeats)
            except RuntimeError as error:
                print(f"{name:24s} failed: {error}")
                continue
            per = floor(program, native_path, args.native_steps, step, Path(folder) / name)
            floor_full = sum(full for full, _ in per.values())
            floor_do = sum(do for _, do in per.values())
            print(f"{name:24s} {python_cost:10.2f} {native_cost:8.3f} {python_cost / native_cost:7.1f} "
                  f"{floor_full:7.3f} {floor_do:7.3f} {native_cost / floor_full:13.1f}")
    print("targets: ratio pythonfmu / native >= 20; native / floor <= 1.5")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(Path(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5]))
    else:
        main()
