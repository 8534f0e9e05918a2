"""The UdeSmc FMU: sliding-mode control with the uncertainty and disturbance estimator, eqs. (24)-(26). model.py is the law, fmu.py its FMU description and slave, model.c its C twin."""
