"""Building, wiring and running the auv-cosim FMUs: FMU build, SSP system structures, master."""
