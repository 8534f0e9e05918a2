"""Controllers of auv-cosim: the paper's observer-based sliding-mode controllers (signDO, UDE, STA) and the
LQI baseline, each a control law keeping the controller contract (common/controller.py) and one FMU description.

Plain Python (stdlib ``math`` only at run time); the FMU slaves wrap it.
"""
