"""The ThirdOrderPlant FMU: the paper's third-order benchmark, eq. (32). model.py is the model, fmu.py its FMU description and slave, model.c its C twin."""
