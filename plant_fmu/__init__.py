"""Plant-side models of auv-cosim: the paper's plants, ocean currents and references, and their FMU descriptions.

Every module here is plain Python that needs only the standard library at run
time, so that the same code runs inside the FMUs, in the reference simulation
and in the tests. A plant keeps the plant contract (common/plant.py).
"""
