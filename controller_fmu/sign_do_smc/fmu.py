"""SignDoSmc FMU: SMC with the sign(sigma) disturbance observer, eqs. (16) + (21)."""
from auv_cosim.controller_fmu.common.sliding_mode import GAIN_DOMAINS
from auv_cosim.controller_fmu.sign_do_smc.model import SignDo
from auv_cosim.vehicle.paper_gains import K1
from auv_cosim.controller_fmu.common.smc_fmu import INTEGRAL_SURFACE, SMC_EXPERIMENT, SMC_VARIABLES, smc_model
from auv_cosim.fmi.checks import non_negative
from auv_cosim.fmi.description import FmuDescription, real_parameter, string_parameter
from auv_cosim.fmi.slave import ModelSlave

FMU = FmuDescription(
    "SignDoSmc", "Sliding-mode controller with sign(sigma) disturbance observer (signDO-SMC), eqs. (16), (21)",
    "controller",
    SMC_VARIABLES + (
        real_parameter("K1", K1, "1", "signDO gain K1 of eq. (21)", non_negative),
        string_parameter("gain_domain", "input", "reading of K1: 'input' u_n = -sign(SB) K1 sign(sigma) (K1 in input "
                         "units), 'sigma' u_n = -(SB)^-1 K1 sign(sigma), 'printed' u_n = -K1 sign(sigma) as printed "
                         "(unstable if SB < 0)", GAIN_DOMAINS)) + INTEGRAL_SURFACE,
    smc_model(lambda p, sb: SignDo(p["K1"], p["gain_domain"], sb)), experiment=SMC_EXPERIMENT)


class SignDoSmc(ModelSlave):
    """u = u_eq + u_n, u_n = -K1 sign(sigma) in the chosen gain domain; the observer has no integrator, so with
    u_saturation anti_windup acts on the integral surface's xi only."""

    fmu = FMU
