"""Fuzzing the FMU state of the native FMUs under AddressSanitizer and UndefinedBehaviorSanitizer.

A serialised FMU state is untrusted input (docs/fmu-guarantees.md). auv_cosim/fmi/c/fuzz/fuzz_state.c is a
structure-aware fuzz target: linked with one native FMU's own ``sources/`` and compiled with
``-fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all`` by the C compiler of the build
(gcc has these sanitizers; no libFuzzer needed), it mutates seed states (the corpus,
``auv_cosim/fmi/c/fuzz/corpus/<FMU>/``, and states it takes itself) with the length and CRC-32 made right, sets them,
steps what it accepts, and fails on any sanitizer report, on a refused state that changed the instance, on an
accepted state that does not serialise back to itself, and on a case that takes longer than 2 s (a hang).

    python -m auv_cosim.builder.native_fuzz [--seconds S] [--seed N] [--write-corpus] [FMU ...]

fuzzes every native FMU of fmus/native for S seconds per parameter set (FUZZ_PARAMETERS), or writes the
corpus (the seed states of every parameter set) with --write-corpus.
"""
import argparse
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from auv_cosim.builder.native import LAYER, compiler, native_fmus, package_folder
from auv_cosim.builder.objects import Objects, link_binary

SANITIZER_FLAGS = ("-std=c99", "-O0", "-g", "-ffp-contract=off", "-fsanitize=address,undefined,float-cast-overflow",
                   "-fno-sanitize-recover=all", "-fno-omit-frame-pointer")
# the parameter sets each FMU is fuzzed with: every mode of its internal data (Gauss-Markov generators, fin
# actuators, the implicit STA, the limited steps of the reference, the sensors' latencies, walks and samples),
# as tests/test_native_layer.py steps them
FUZZ_PARAMETERS = {
    "ThirdOrderPlant": [()],
    "OceanCurrent": [(), ("profile_y=gauss_markov", "profile_z=gauss_markov", "gm_sample_time=0.0025",
                          "Vc_profile=gauss_markov", "seed=11")],
    "SignDoSmc": [(), ("u_saturation=1", "u_limit=0.3")],
    "UdeSmc": [("u_saturation=1", "u_limit=0.3")],
    "StaSmc": [(), ("discretisation=implicit", "u_saturation=1", "u_limit=0.3")],
    "AuvPlant": [(), ("fin_actuator=1", "uncertainty=0.2", "uncertainty_seed=3")],
    "Reference": [(), ("heading_mode=steps_limited", "heading_start_time=0.1", "depth_start_time=0.2"),
                  ("heading_mode=sine", "depth_mode=sine")],
    "LqiController": [("u_saturation=1", "u_limit=0.3")],
    "NpsAuv": [(), ("fin_actuator=1", "uncertainty=0.1", "uncertainty_seed=2")],
    "AuvSensors": [(), ("v_latency=3", "v_noise_std=0.01", "psi_latency=7", "psi_sample_period=0.002",
                        "psi_bias_walk=0.001", "r_resolution=0.01", "q_bias_0=0.002", "theta_sample_period=0.001",
                        "z_latency=250", "z_bias_walk=0.01", "seed=5")],
}
CASE_TIMEOUT = 60.0  # s: a whole run's hang guard, beyond the per-case limit of the target


def fuzz_dir():
    """The fuzz target and its corpus, beside the C FMI layer."""
    return package_folder(LAYER) / "c" / "fuzz"


def sanitizer_problem(cc=None):
    """Why the compiler cannot build a sanitised program that runs here, or None."""
    with tempfile.TemporaryDirectory() as folder:
        source, program = Path(folder) / "probe.c", Path(folder) / "probe"
        source.write_text("int main(void) { return 0; }\n")
        try:
            built = subprocess.run([cc or compiler(), *SANITIZER_FLAGS, "-o", str(program), str(source)],
                                   capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.TimeoutExpired) as error:
            return f"the C compiler did not run: {error}"
        if built.returncode != 0:
            return f"the C compiler has no {SANITIZER_FLAGS[4]}: {built.stderr.strip()[:200]}"
        ran = subprocess.run([str(program)], capture_output=True, text=True, timeout=60)
        return None if ran.returncode == 0 else f"a sanitised program does not run here: {ran.stderr.strip()[:200]}"


def build_fuzzer(native_fmu, output, cc=None, objects=None):
    """The fuzz target of one native FMU (its file), compiled from the FMU's own sources/ and fuzz_state.c, each
    file through objects (auv_cosim.builder.objects: the layer the FMUs share compiled once)."""
    output = Path(output)
    sources = output.parent / f"{output.name}-sources"
    shutil.rmtree(sources, ignore_errors=True)
    with zipfile.ZipFile(native_fmu) as archive:
        for name in archive.namelist():
            if name.startswith("sources/") and not name.endswith("/"):
                (sources / Path(name).name).parent.mkdir(parents=True, exist_ok=True)
                (sources / Path(name).name).write_bytes(archive.read(name))
    return link_binary(sources, output, cc or compiler(), SANITIZER_FLAGS, (*SANITIZER_FLAGS, "-lm"), objects,
                       extra=(fuzz_dir() / "fuzz_state.c",))


def corpus_dir(fmu):
    return fuzz_dir() / "corpus" / fmu


def run_fuzzer(program, fmu, parameters, seconds, seed=1, write_seeds=None):
    """One run of a fuzz target: (return code, its output). write_seeds: a folder to write its seed states to
    instead of fuzzing."""
    arguments = [str(program), str(seconds), str(seed), str(corpus_dir(fmu)), *parameters]
    if write_seeds is not None:
        arguments[1] = "write-seeds=" + str(write_seeds)
    done = subprocess.run(arguments, capture_output=True, text=True, timeout=CASE_TIMEOUT + seconds,
                          cwd=Path(program).parent)
    return done.returncode, done.stdout + done.stderr


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m auv_cosim.builder.native_fuzz", description=__doc__.split("\n")[0])
    parser.add_argument("fmus", nargs="*", help="native FMUs to fuzz (default: all)")
    parser.add_argument("--native", default="fmus/native", help="the folder of the native FMUs (fmus/native)")
    parser.add_argument("--seconds", type=float, default=10.0, help="per parameter set (10)")
    parser.add_argument("--seed", type=int, default=1, help="of the mutations (1)")
    parser.add_argument("--write-corpus", action="store_true", help="write auv_cosim/fmi/c/fuzz/corpus/ instead of fuzzing")
    args = parser.parse_args(argv)
    problem = sanitizer_problem()
    if problem:
        print(f"native_fuzz: {problem}", file=sys.stderr)
        return 2
    failed = 0
    with tempfile.TemporaryDirectory() as folder:
        objects = Objects(Path(folder) / "objects")
        for fmu in args.fmus or native_fmus():
            program = build_fuzzer(Path(args.native) / f"{fmu}.fmu", Path(folder) / fmu, objects=objects)
            for number, parameters in enumerate(FUZZ_PARAMETERS[fmu]):
                if args.write_corpus:
                    corpus_dir(fmu).mkdir(parents=True, exist_ok=True)
                    code, output = run_fuzzer(program, fmu, parameters, 0, write_seeds=corpus_dir(fmu) / f"p{number}")
                else:
                    code, output = run_fuzzer(program, fmu, parameters, args.seconds, args.seed)
                failed += code != 0
                print(f"{fmu} {' '.join(parameters) or '(defaults)'}: {output.strip().splitlines()[-1]}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
