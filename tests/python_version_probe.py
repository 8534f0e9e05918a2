"""The pure-Python models of a few FMUs on recorded inputs, under whichever interpreter runs this file.

    python tests/python_version_probe.py PROJECT PYTHONFMU_FOLDER < cases.json > rows.json

Run by tests/test_python_versions.py in a subprocess of each supported Python: it needs no installed
package. auv_cosim is laid out as pyproject.toml's package-dir mappings say (auv_cosim/ and, for
auv_cosim.plant_fmu and auv_cosim.controller_fmu, the project's top-level folders), and pythonfmu, which
the FMI layer's descriptions import, is the pure-Python package found in PYTHONFMU_FOLDER. Each case is
{"fmu": name, "parameters": {...}, "h": hex, "inputs": [[hex, ...], ...]}; its answer the rows of outputs
after model.start and after each model.step (as auv_cosim.fmi.slave.ModelSlave calls them), as float.hex.
"""
import json
import sys
import types


def load_project(project, pythonfmu_folder):
    sys.path.insert(0, pythonfmu_folder)
    package = types.ModuleType("auv_cosim")
    package.__path__ = [f"{project}/auv_cosim", project]  # auv_cosim.fmi, ...; auv_cosim.plant_fmu -> plant_fmu/
    sys.modules["auv_cosim"] = package
    from auv_cosim import registry

    return registry.fmus()


def rows(description, case):
    model = description.build(case["parameters"])
    h = float.fromhex(case["h"])
    start = tuple(float(v.start) for v in description.inputs)
    answer = [model.start(0.0, start)]
    for n, row in enumerate(case["inputs"]):
        answer.append(model.step(n * h, h, tuple(float.fromhex(v) for v in row)))
    return [[float(v).hex() for v in outputs] for outputs in answer]


if __name__ == "__main__":
    fmus = load_project(sys.argv[1], sys.argv[2])
    json.dump([rows(fmus[case["fmu"]], case) for case in json.load(sys.stdin)], sys.stdout)
