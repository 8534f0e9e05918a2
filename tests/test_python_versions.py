"""The same numbers on every supported Python (requires-python >= 3.11): the pure-Python models, run by each
interpreter of 3.11, 3.12 and 3.13 found on this machine, give the native C models' outputs bit for bit.

Python 3.12 changed how sum() adds floats (auv_cosim.plant_fmu.common.summation); the cases below are the models whose
numbers pass through a sum of floats: the Reference's limited and unlimited heading steps (a sum at every step),
the AuvPlant with 20 % uncertainty (the surface's mismatch at start, the zero-order hold's matrices and a
matrix-vector product at every step), a sliding-mode controller (S A) and the LQI (its feedforward row). Each
interpreter runs tests/python_version_probe.py in a subprocess, with no installed package; the C models run in
this process through fmpy. An interpreter that is not installed is skipped, with the reason.
"""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import pythonfmu

from auv_cosim import registry
from tests.native_support import native_folder, recorded_inputs, run

PROJECT = Path(__file__).resolve().parent.parent
PROBE = Path(__file__).resolve().parent / "python_version_probe.py"
VERSIONS = ("3.11", "3.12", "3.13")  # every minor version pyproject.toml's requires-python admits today
H = 0.01  # s: the step of every case
CASES = (  # (FMU, parameters, steps): 80 s and 40 s of heading steps (the first at 0 s), 2 s of the others
    ("Reference", {"heading_mode": "steps_limited", "heading_period": 35.0}, 8000),
    ("Reference", {"heading_mode": "steps", "heading_period": 20.0}, 4000),
    ("AuvPlant", {"uncertainty": 0.2, "uncertainty_seed": 1}, 200),
    ("SignDoSmc", {}, 200),
    ("LqiController", {}, 200),
    ("AuvSensors", {"psi_latency": 3, "z_bias_walk": 0.01, "r_resolution": 0.01, "v_noise_std": 0.01,
                    "theta_sample_period": 0.01}, 200),
)


def _interpreter(version):
    """A command that runs Python version (e.g. "3.12"), or None: this one, python3.12 on PATH, or pyenv's."""
    candidates = [sys.executable, shutil.which(f"python{version}")]
    candidates += sorted(str(p) for p in Path.home().glob(f".pyenv/versions/{version}.*/bin/python{version}"))
    for candidate in filter(None, candidates):
        done = subprocess.run([candidate, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                              capture_output=True, text=True, timeout=60)
        if done.returncode == 0 and done.stdout.strip() == version:
            return candidate
    return None


def _cases():
    """The cases with their recorded inputs (seeded, within each input's usual range), as the probe reads them."""
    found = []
    for index, (fmu, parameters, steps) in enumerate(CASES):
        count = len(registry.fmu(fmu).inputs)
        inputs = recorded_inputs(count, steps, seed=index + 1, scale=0.3)
        found.append({"fmu": fmu, "parameters": parameters, "h": H.hex(),
                      "inputs": [[v.hex() for v in row] for row in inputs]})
    return found


@pytest.fixture(scope="module")
def native_rows(fmu_dir):
    """The C models' outputs of every case, as float.hex, from the native FMUs through fmpy."""
    folder = native_folder(fmu_dir)
    answers = []
    for case in _cases():
        inputs = [[float.fromhex(v) for v in row] for row in case["inputs"]]
        rows = run(folder / f"{case['fmu']}.fmu", case["parameters"], inputs, h=H)
        answers.append([[float(v).hex() for v in row] for row in rows])
    return answers


@pytest.mark.parametrize("version", VERSIONS)
def test_every_python_gives_the_c_models_numbers_bit_for_bit(native_rows, tmp_path, version):
    interpreter = _interpreter(version)
    if interpreter is None:
        pytest.skip(f"no Python {version} here (not this interpreter, not python{version} on PATH, not under "
                    f"~/.pyenv/versions)")
    (tmp_path / "pythonfmu").symlink_to(Path(pythonfmu.__file__).parent)  # pure Python: the only package it needs
    done = subprocess.run([interpreter, "-I", str(PROBE), str(PROJECT), str(tmp_path)],
                          input=json.dumps(_cases()), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    for (fmu, parameters, _), python, c in zip(CASES, json.loads(done.stdout), native_rows):
        differing = [n for n, (a, b) in enumerate(zip(python, c)) if a != b]
        assert len(python) == len(c) and not differing, (
            f"Python {version}: {fmu} {parameters}: {len(differing)} of {len(c)} rows differ from the C model, "
            f"the first after step {differing[0] if differing else len(python)}")
