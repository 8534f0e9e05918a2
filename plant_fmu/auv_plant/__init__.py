"""The AuvPlant FMU: the NPS AUV II's linearised steering and diving planes, eqs. (2)-(5). model.py is the model, fmu.py its FMU description and slave, model.c its C twin."""
