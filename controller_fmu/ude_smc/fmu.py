"""UdeSmc FMU: SMC with the uncertainty and disturbance estimator, eqs. (16) + (26)."""
from auv_cosim.controller_fmu.ude_smc.model import Ude
from auv_cosim.vehicle.paper_gains import K2, TAU
from auv_cosim.controller_fmu.common.smc_fmu import INTEGRAL_SURFACE, SMC_EXPERIMENT, SMC_VARIABLES, smc_model
from auv_cosim.fmi.checks import non_negative, positive
from auv_cosim.fmi.description import FmuDescription, real_parameter
from auv_cosim.fmi.slave import ModelSlave

FMU = FmuDescription(
    "UdeSmc", "Sliding-mode controller with uncertainty and disturbance estimator (UDE-SMC), eqs. (16), (26)",
    "controller",
    SMC_VARIABLES + (
        real_parameter("tau", TAU, "s", "UDE low-pass filter time constant tau of eq. (24), tau > 0", positive),
        real_parameter("K2", K2, "1/s", "UDE gain K2 of eq. (26) (derived with K2 = K)", non_negative),
        ) + INTEGRAL_SURFACE,
    smc_model(lambda p, sb: Ude(p["tau"], p["K2"], sb)), experiment=SMC_EXPERIMENT)


class UdeSmc(ModelSlave):
    """u = u_eq + u_n, u_n = -(SB)^-1 / tau [sigma + K2 int sigma], int sigma integrated conditionally when limited."""

    fmu = FMU
