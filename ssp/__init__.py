"""System structures of the project: the scenario table (scenarios.py, the single source of every system's numbers),
the writer of its .ssd files and .ssp archives (writer.py), the generated systems/*.ssd and the -fins designs
(designs/). The SSP 1.0 format itself (reading, checking, units) is auv_cosim.ssp_format."""
