"""The Reference FMU: the heading and depth references and their derivatives. model.py is the model, fmu.py its FMU description and slave, model.c its C twin."""
