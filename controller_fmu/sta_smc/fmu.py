"""StaSmc FMU: SMC with the super-twisting disturbance observer, eqs. (16) + (31)."""
from auv_cosim.controller_fmu.common.sliding_mode import DISCRETISATIONS, GAIN_DOMAINS
from auv_cosim.controller_fmu.sta_smc.model import Sta
from auv_cosim.vehicle.paper_gains import K3, K4
from auv_cosim.controller_fmu.common.smc_fmu import INTEGRAL_SURFACE, SMC_EXPERIMENT, SMC_VARIABLES, smc_model
from auv_cosim.fmi.checks import non_negative
from auv_cosim.fmi.description import FmuDescription, real_parameter, string_parameter
from auv_cosim.fmi.slave import ModelSlave

FMU = FmuDescription(
    "StaSmc", "Sliding-mode controller with super-twisting disturbance observer (STA-SMC), eqs. (16), (31)",
    "controller",
    SMC_VARIABLES + (
        real_parameter("K3", K3, "1", "STA gain K3 of eq. (31)", non_negative),
        real_parameter("K4", K4, "1/s", "STA gain K4 of eq. (31)", non_negative),
        string_parameter("gain_domain", "sigma", "reading of K3, K4: 'sigma' u_n = (SB)^-1 (...) (gains act on "
                         "sigma', as eq. 26 does), 'input' u_n = sign(SB) (...), 'printed' u_n = (...) as printed "
                         "(unstable if SB < 0)", GAIN_DOMAINS),
        string_parameter("discretisation", "explicit", "'explicit': w from sigma_k, v by explicit Euler (the "
                         "paper's numbers); 'implicit': the closed-form implicit step of Brogliato, Polyakov & Efimov "
                         "(2020) with the h of the step just made (sigma gain domain only; the first sample, before "
                         "any step, is the explicit one)", DISCRETISATIONS),
        ) + INTEGRAL_SURFACE,
    smc_model(lambda p, sb: Sta(p["K3"], p["K4"], p["gain_domain"], sb, p["discretisation"])),
    experiment=SMC_EXPERIMENT)


class StaSmc(ModelSlave):
    """u = u_eq + u_n, u_n = -K3 |sigma|^(1/2) sign(sigma) + v, v' = -K4 sign(sigma), in a gain domain,
    explicit or implicit, v integrated conditionally when limited."""

    fmu = FMU
