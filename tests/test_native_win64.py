"""The native FMUs' win64 binaries (cross-compiled with mingw-w64), run under wine by a plain Windows C host.

Skipped, with the reason, where mingw-w64 or wine is missing. The Windows C library's transcendental
functions (sin, exp, log, ...) are not glibc's, so the win64 numbers are compared with the Linux binary's
to 1e-12 (relative to max(1, |value|)), and are equal bit for bit where a model needs only arithmetic and
sqrt.
"""
import os
import shutil
import struct
import subprocess
import zipfile

import pytest
from fmpy import read_model_description

from auv_cosim.builder.native import WIN64_COMPILER, native_fmus, win64_compiler
from tests.native_support import native_folder, recorded_inputs, run

WINE = shutil.which("wine64") or shutil.which("wine")
pytestmark = [
    pytest.mark.skipif(win64_compiler() is None, reason=f"{WIN64_COMPILER} (mingw-w64) is not installed: no win64 "
                       "binaries (apt-get install gcc-mingw-w64-x86-64)"),
    pytest.mark.skipif(WINE is None, reason="wine is not installed: the win64 binaries cannot run here "
                       "(apt-get install wine64)"),
]
H = 1e-2  # s
STEPS = 300
ARITHMETIC_ONLY = ("ThirdOrderPlant", "SignDoSmc", "UdeSmc", "StaSmc", "LqiController")  # +, -, *, /, sqrt

HOST_SOURCE = r"""
/* A plain Windows FMI 2.0 importer: load the DLL, initialise with the defaults, then for each of the steps
 * read a line of the input file ("v1 v2 ..."), set the inputs, doStep and print the outputs (%.17g). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <windows.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String i, fmi2Status s, fmi2String c, fmi2String m, ...)
{
    va_list a; va_start(a, m); vfprintf(stderr, m, a); va_end(a); fputc('\n', stderr);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)GetProcAddress(library, #name)

int main(int argc, char **argv)
{
    /* dll guid h steps inputs.txt n_inputs vr... n_outputs vr... */
    HMODULE library = LoadLibraryA(argv[1]);
    if (!library) { fprintf(stderr, "LoadLibrary failed: %lu\n", GetLastError()); return 1; }
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2GetReal); LOAD(fmi2DoStep);
    double h = atof(argv[3]);
    long steps = atol(argv[4]);
    FILE *file = fopen(argv[5], "r");
    int at = 6, n_in = atoi(argv[at++]);
    fmi2ValueReference in[64], out[64]; double in_values[64], out_values[64];
    for (int i = 0; i < n_in; i++) in[i] = (fmi2ValueReference)atol(argv[at++]);
    int n_out = atoi(argv[at++]);
    for (int i = 0; i < n_out; i++) out[i] = (fmi2ValueReference)atol(argv[at++]);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("win64", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || !file) return 1;
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    if (fmi2ExitInitializationMode(c) != fmi2OK) return 1;
    for (long n = 0; n < steps; n++) {
        for (int i = 0; i < n_in; i++)
            if (fscanf(file, "%lf", &in_values[i]) != 1) return 1;
        fmi2SetReal(c, in, n_in, in_values);
        if (fmi2DoStep(c, n * h, h, fmi2True) != fmi2OK) return 1;
        fmi2GetReal(c, out, n_out, out_values);
        for (int i = 0; i < n_out; i++) printf("%.17g%c", out_values[i], i + 1 < n_out ? ' ' : '\n');
    }
    return 0;
}
"""


@pytest.fixture(scope="module")
def native(fmu_dir):
    return native_folder(fmu_dir)


@pytest.fixture(scope="module")
def windows(tmp_path_factory):
    """(the Windows host, the environment wine runs it in: its own prefix, no debug output)."""
    import fmpy

    folder = tmp_path_factory.mktemp("win64_host")
    source = folder / "host.c"
    source.write_text(HOST_SOURCE)
    host = folder / "host.exe"
    headers = os.path.join(os.path.dirname(fmpy.__file__), "c-code")
    subprocess.run([win64_compiler(), "-std=c99", "-O2", "-I", headers, "-o", str(host), str(source)],
                   check=True, capture_output=True, text=True)
    environment = {**os.environ, "WINEPREFIX": str(folder / "prefix"), "WINEDEBUG": "-all", "WINEDLLOVERRIDES":
                   "mscoree,mshtml="}
    return host, environment


@pytest.mark.parametrize("fmu", native_fmus())
def test_the_win64_binary_runs_under_wine_with_the_linux_numbers(native, windows, fmu, tmp_path):
    host, environment = windows
    path = native / f"{fmu}.fmu"
    with zipfile.ZipFile(path) as archive:
        dll = tmp_path / f"{fmu}.dll"
        dll.write_bytes(archive.read(f"binaries/win64/{fmu}.dll"))
    description = read_model_description(str(path))
    inputs = [v.valueReference for v in description.modelVariables if v.causality == "input"]
    outputs = [v.valueReference for v in description.modelVariables if v.causality == "output"]
    rows = recorded_inputs(len(inputs), STEPS, seed=3, scale=0.3) if inputs else [[]] * STEPS
    input_file = tmp_path / "inputs.txt"
    input_file.write_text("".join(" ".join(repr(v) for v in row) + "\n" for row in rows))
    command = [WINE, str(host), str(dll), description.guid, repr(H), str(STEPS), str(input_file), str(len(inputs)),
               *map(str, inputs), str(len(outputs)), *map(str, outputs)]
    done = subprocess.run(command, capture_output=True, text=True, env=environment, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    windows_rows = [[float(v) for v in line.split()] for line in done.stdout.splitlines() if line.strip()]
    linux_rows = run(path, (), rows, H)[1:]
    assert len(windows_rows) == len(linux_rows) == STEPS
    for windows_row, linux_row in zip(windows_rows, linux_rows):
        for a, b in zip(windows_row, linux_row):
            assert abs(a - b) <= 1e-12 * max(1.0, abs(b)), (fmu, a, b)
    if fmu in ARITHMETIC_ONLY:
        assert [struct.pack("d", v) for row in windows_rows for v in row] == \
            [struct.pack("d", v) for row in linux_rows for v in row]
