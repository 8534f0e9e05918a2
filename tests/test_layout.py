"""The project's layout: one folder per component with its Python and C side by side, and folders that depend
one way only (the vehicle at the bottom, then plants, then controllers; the SSP format below the systems)."""
import ast
import re
from pathlib import Path

import pytest

from auv_cosim import registry
from auv_cosim.builder import native

ROOT = Path(__file__).resolve().parents[1]
NO_C_MODEL = "NO_C_MODEL.md"  # a component without a C twin says why in this file


def component_folders():
    return {name: native.component_folder(name) for name in registry.fmus()}


@pytest.mark.parametrize("fmu", list(registry.fmus()))
def test_every_component_has_its_model_fmu_readme_and_c_twin_or_a_reason(fmu):
    folder = component_folders()[fmu]
    for name in ("model.py", "fmu.py", "README.md"):
        assert (folder / name).is_file(), f"{fmu}: {folder / name} is missing"
    reason = folder / NO_C_MODEL
    assert (folder / "model.c").is_file() or (reason.is_file() and reason.read_text().strip()), \
        f"{fmu}: neither model.c nor a {NO_C_MODEL} stating why in {folder}"


def test_every_component_with_a_c_twin_is_built_natively():
    with_c = [name for name, folder in component_folders().items() if (folder / "model.c").is_file()]
    assert native.native_fmus() == with_c


def _project_imports(path):
    """The auv_cosim subpackages (first level) a module imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("auv_cosim."):
            found.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            found |= {alias.name.split(".")[1] for alias in node.names if alias.name.startswith("auv_cosim.")}
    return found


# folder -> the auv_cosim subpackages it may import (its layer and the ones below it)
ALLOWED = {
    "vehicle": {"vehicle", "fmi"},
    "plant_fmu": {"vehicle", "fmi", "plant_fmu"},
    "controller_fmu": {"vehicle", "fmi", "plant_fmu", "controller_fmu"},
}


@pytest.mark.parametrize("folder", sorted(ALLOWED))
def test_folders_import_only_the_layers_below_them(folder):
    for path in sorted((ROOT / folder).rglob("*.py")):
        extra = _project_imports(path) - ALLOWED[folder]
        assert not extra, f"{path.relative_to(ROOT)} imports auv_cosim.{', auv_cosim.'.join(sorted(extra))}"


# package -> the auv_cosim subpackages it must never import (each would close a cycle)
NEVER = {
    "auv_cosim/ssp_format": {"ssp", "design", "builder", "master", "study", "plant_fmu", "controller_fmu", "vehicle"},
    "auv_cosim/design": {"ssp", "study", "master"},  # the system table (ssp/) uses the design tool, not back
    "auv_cosim/builder": {"ssp", "study", "design"},  # ssp/writer.py builds archives with it
    "auv_cosim/study/sweep": {"study.report"},  # the report runs on the sweep engine
}


def _study_imports(path):
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("auv_cosim.study.report"):
            found.add("study.report")
    return found


@pytest.mark.parametrize("package", sorted(NEVER))
def test_no_cycle_between_folders(package):
    for path in sorted((ROOT / package).rglob("*.py")):
        imported = _project_imports(path) | _study_imports(path)
        bad = imported & NEVER[package]
        assert not bad, f"{path.relative_to(ROOT)} imports auv_cosim.{', auv_cosim.'.join(sorted(bad))}"


def test_the_plants_never_import_a_controller():
    for path in sorted((ROOT / "plant_fmu").rglob("*.py")):
        assert "controller_fmu" not in _project_imports(path), path


# --- the C models' data, generated from the Python data ---------------------------------------------------------
DATA_LITERALS = ("5454.54", "13587.0", "53400.0", "-13.58", "2038.0", "1.662e-4", "1.5707963267948966", "-5.5e-2",
                 "0.0012,", "0.012, THRUST", "0.061}")  # numbers once typed into the C by hand


def test_no_hand_written_c_file_carries_the_python_data():
    sources = [path for folder in ("plant_fmu", "controller_fmu", "vehicle") for path in (ROOT / folder).rglob("*.[ch]")]
    assert sources
    for path in sources:
        text = path.read_text()
        found = [literal for literal in DATA_LITERALS if literal in text]
        assert not found, f"{path.relative_to(ROOT)} types in {found}: generate it (auv_cosim/builder/c_data.py)"


def _compile_and_print(tmp_path, header, text, body):
    """Compile a C program including the generated header (after the definitions it needs), run it and return
    the doubles it prints with %.17g, read back by Python."""
    import shutil
    import subprocess

    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        pytest.skip("no C compiler")
    (tmp_path / header).write_text(text)
    program = tmp_path / "print_data.c"
    program.write_text(body)
    binary = tmp_path / "print_data"
    subprocess.run([compiler, "-std=c99", "-Wall", "-Werror", "-o", str(binary), str(program)], check=True)
    return [float(word) for word in subprocess.run([str(binary)], capture_output=True, text=True, check=True)
            .stdout.split()]


def test_the_generated_vehicle_data_reads_back_as_the_python_numbers_in_c(tmp_path):
    from auv_cosim.builder import c_data
    from auv_cosim.vehicle import nps_auv2

    body = '#include <stdio.h>\n#define COEFFICIENT_COUNT 20\n#include "vehicle_data.h"\nint main(void) {\n' \
           '  printf("%.17g %.17g %.17g %.17g %.17g %.17g", LENGTH, WEIGHT, MASS, IZ, IY, ZG);\n' \
           '  for (int i = 0; i < COEFFICIENT_COUNT; i++) printf(" %.17g %d %d", PRIMED[i], SCALING[i][0], SCALING[i][1]);\n' \
           '  return 0;\n}\n'
    printed = _compile_and_print(tmp_path, "vehicle_data.h", c_data.vehicle_data(), body)
    expected = [nps_auv2.LENGTH, nps_auv2.WEIGHT, nps_auv2.MASS, nps_auv2.IZ, nps_auv2.IY, nps_auv2.ZG]
    primed = {**nps_auv2.STEERING, **nps_auv2.DIVING}
    for name in nps_auv2.HYDRODYNAMIC_COEFFICIENTS:
        expected += [primed[name], *nps_auv2.SCALING[name]]
    assert printed == expected


def test_the_generated_current_profiles_read_back_as_the_python_numbers_in_c(tmp_path):
    from auv_cosim.builder import c_data
    from auv_cosim.plant_fmu.ocean_current.model import PROFILES

    body = '#include <stdio.h>\n#include "current_profiles.h"\nint main(void) {\n' \
           '  for (unsigned i = 0; i < sizeof PROFILES / sizeof PROFILES[0]; i++)\n' \
           '    printf(" %.17g %.17g %.17g %.17g", PROFILES[i].bias, PROFILES[i].amplitude, PROFILES[i].omega, ' \
           'PROFILES[i].phase);\n  return 0;\n}\n'
    printed = _compile_and_print(tmp_path, "current_profiles.h", c_data.current_profiles(), body)
    assert printed == [value for profile in PROFILES.values() for value in profile]


def test_a_value_without_an_exact_c_literal_is_refused():
    from auv_cosim.builder import c_data

    with pytest.raises(c_data.DataError, match="not a finite double"):
        c_data.c_double(float("inf"))
    assert float(c_data.c_double(0.1 + 0.2)) == 0.1 + 0.2 and c_data.c_double(5) == "5.0"


PATH_IN_TEXT = re.compile(r"(?<![\w./-])((?:docs|plant_fmu|controller_fmu|vehicle|ssp|auv_cosim|tests|benchmarks|scripts)"
                          r"/[\w./-]*\w\.(?:py|c|h|md|ssd|ssv|txt|csv|png))")


def _docstrings(path):
    tree = ast.parse(path.read_text())
    nodes = [tree] + [node for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.ClassDef))]
    return [ast.get_docstring(node) or "" for node in nodes]


def test_every_file_a_docstring_cites_is_inside_the_repository():
    missing = []
    for folder in ("auv_cosim", "plant_fmu", "controller_fmu", "vehicle", "ssp", "benchmarks", "scripts"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for text in _docstrings(path):
                assert "/work/" not in text and "../shared" not in text, f"{path}: cites a path outside the repository"
                missing += [f"{path.relative_to(ROOT)}: {cited}" for cited in PATH_IN_TEXT.findall(text)
                            if "<" not in cited and not (ROOT / cited).exists()]
    assert not missing, missing
