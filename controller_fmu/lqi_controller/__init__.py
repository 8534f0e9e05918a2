"""The LqiController FMU: the linear LQI baseline. model.py is the law, fmu.py its FMU description and slave, model.c its C twin."""
