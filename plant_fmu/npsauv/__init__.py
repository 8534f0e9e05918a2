"""The NpsAuv FMU: the nonlinear 6-DOF NPS AUV II. model.py is the model, fmu.py its FMU description and slave, model.c its C twin."""
