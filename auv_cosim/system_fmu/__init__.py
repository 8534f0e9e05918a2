"""A whole system as one FMI 2.0 co-simulation FMU: its FMUs and SSD inside, stepped by the project's master loop.

fmi2 (calling an FMU through plain ctypes), system (the inner FMUs of one run),
slave (the pythonfmu slave of the system FMU); auv_cosim.builder.system_fmus writes them.
These modules use the standard library only, so that the FMU needs nothing installed.
"""
