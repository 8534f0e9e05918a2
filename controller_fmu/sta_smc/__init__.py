"""The StaSmc FMU: sliding-mode control with the super-twisting observer, eq. (31). model.py is the law, fmu.py its FMU description and slave, model.c its C twin."""
