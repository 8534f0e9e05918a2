"""The OceanCurrent FMU: the paper's ocean currents, eqs. (49)-(51), and physical currents. model.py is the model, fmu.py its FMU description and slave, model.c its C twin."""
