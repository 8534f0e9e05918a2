"""What the three SMC FMUs share: u = u_eq + u_n (eqs. 14, 16, 17) for any 3-state single-input plane.

SMC_VARIABLES are their common variables (nominal model, surface, K, output limit,
the plane inputs and the outputs); each FMU appends its observer's parameters and
builds its model with smc_model(observer); every one declares INTEGRAL_SURFACE (the integral
sliding surface's S_I, and ANTI_WINDUP for its integrator and the observer's, if the observer integrates). Each doStep first advances the observer
over the step with the previous sample, then samples the inputs (the states at the
end of the step, as the master set them); the outputs hold until the next sample.
"""
from auv_cosim.controller_fmu.common.controller import PLANT_UNITS, plane_input_variables
from auv_cosim.controller_fmu.common.sliding_mode import SlidingModeController
from auv_cosim.vehicle.paper_gains import K, SURFACE_Z
from auv_cosim.fmi.checks import finite, positive
from auv_cosim.fmi.description import boolean_parameter, real_output, real_parameter
from auv_cosim.vehicle import nps_auv2
from auv_cosim.vehicle.planes import diving_matrices
from auv_cosim.vehicle.experiments import AUV_EXPERIMENT

# the DefaultExperiment of the SMC FMUs: that of the AUV systems, whose diving plane is their default model
SMC_EXPERIMENT = AUV_EXPERIMENT
A_DEFAULT, B_DEFAULT = diving_matrices()  # default nominal model: the AUV diving plane at design speed
OUTPUTS = {
    "u": "control u = u_eq + u_n (saturated if u_saturation), held until the next sample",
    "u_eq": "equivalent control of eq. (16)",
    "u_n": "observer control u_n = -e_hat of eq. (17)",
    "sigma": "sliding variable sigma = S (x - x_r) of eq. (12)",
    "e_hat": "estimate of the lumped uncertainty e",
}

SMC_VARIABLES = (
    tuple(real_parameter(f"A{i + 1}{j + 1}", A_DEFAULT[i][j], "1",
                         f"nominal model A[{i + 1},{j + 1}] ({PLANT_UNITS}); default: AUV diving plane")
          for i in range(3) for j in range(3))
    + tuple(real_parameter(f"B{i + 1}", B_DEFAULT[i], "1", f"nominal input matrix B[{i + 1}]") for i in range(3))
    + tuple(real_parameter(f"S{i + 1}", SURFACE_Z[i], "1", f"sliding surface S[{i + 1}] of eq. (12)") for i in range(3))
    + (real_parameter("K", K, "1/s", "sigma feedback gain K of eq. (16), K > 0", positive),
       boolean_parameter("u_saturation", False, "clamp u to +-u_limit"),
       real_parameter("u_limit", nps_auv2.FIN_LIMIT, "1", "output limit when u_saturation (default: the NPS AUV II "
                      "fin limit in rad)", positive))
    + plane_input_variables(3)
    + tuple(real_output(name, 0.0, "1", text) for name, text in OUTPUTS.items())
)


ANTI_WINDUP = boolean_parameter("anti_windup", True, "with u_saturation: conditional integration of the observer's "
                                "integrator (UDE, STA) and of the integral surface's xi (frozen while u_eq + u_n is "
                                "beyond +-u_limit and the increment pushes it further out); false: the integrators run "
                                "free behind the clamp. No effect without u_saturation")
INTEGRAL_GAIN = real_parameter(
    "integral_gain", 0.0, "1/s", "integral sliding surface: S_I of sigma = S (x - x_r) + S_I int (x3 - x_r3) dt "
    "(x3: heading psi on the steering plane, depth z on the diving plane); u_eq of eq. (16) gains S_I (x3 - x_r3) in "
    "its bracket. 0: the surface of eq. (12), bit for bit; for a stable sliding motion S_I has the sign of S3 "
    "(auv-cosim design --integral places it)", finite)
INTEGRAL_SURFACE = (ANTI_WINDUP, INTEGRAL_GAIN)  # appended by every SMC FMU after its observer's parameters


def smc_model(observer):
    """The model factory of an SMC FMU whose observer is observer(parameters, S B)."""
    def model(p):
        a = tuple(tuple(p[f"A{i}{j}"] for j in (1, 2, 3)) for i in (1, 2, 3))
        b = (p["B1"], p["B2"], p["B3"])
        s = (p["S1"], p["S2"], p["S3"])
        limit = p["u_limit"] if p["u_saturation"] else None
        return SlidingModeController(a, b, s, p["K"], lambda sb: observer(p, sb), limit, p[ANTI_WINDUP.name],
                                     p[INTEGRAL_GAIN.name])
    return model
