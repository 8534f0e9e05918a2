"""The SignDoSmc FMU: sliding-mode control with the sign(sigma) disturbance observer, eq. (21). model.py is the law, fmu.py its FMU description and slave, model.c its C twin."""
