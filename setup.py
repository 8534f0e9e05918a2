"""The package list of auv_cosim, found rather than listed (pyproject.toml holds everything else): the package
itself and its subpackages, and the top-level folders installed as its subpackages with every folder below
them, so that a new component folder (plant_fmu/<name>/, controller_fmu/<name>/) is installed with no line to add."""
from setuptools import find_packages, setup

TOP_LEVEL = {"plant_fmu": "auv_cosim.plant_fmu", "controller_fmu": "auv_cosim.controller_fmu",
             "vehicle": "auv_cosim.vehicle", "ssp": "auv_cosim.ssp"}  # folder -> package (pyproject's package-dir)

packages = find_packages(include=["auv_cosim", "auv_cosim.*"])
for folder, package in TOP_LEVEL.items():
    packages += [package] + [f"{package}.{name}" for name in find_packages(folder)]
setup(packages=packages)
