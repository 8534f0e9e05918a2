"""Observer-based sliding-mode controllers of the paper: signDO, UDE and STA.

Plain Python (stdlib ``math`` only at run time); the FMU slaves wrap it.
"""
