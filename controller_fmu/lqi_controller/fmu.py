"""LqiController FMU: the LQI baseline u = u_ff - Kx (x - x_r) - Ki xi, xi' = x3 - x_r3 (controller_fmu/lqi_controller/model.py).

Defaults: the AUV diving plane, as the SMC FMUs: its nominal model at the design speed and
the gains auv_cosim.design.lqi.plane_gains("diving", *diving_matrices()) gives by Bryson's
rule (e_max = 0.2 m, T_i = 10 s, u_max = 0.349 rad). Run-time modules cannot import scipy,
so the numbers are written out (the design's, to its 12 significant digits); tests/test_lqi.py
checks that they equal the design's.
"""
from auv_cosim.controller_fmu.common.controller import PLANT_UNITS, plane_input_variables
from auv_cosim.controller_fmu.lqi_controller.model import LqiLaw
from auv_cosim.fmi.checks import positive
from auv_cosim.fmi.description import FmuDescription, boolean_parameter, real_output, real_parameter
from auv_cosim.fmi.slave import ModelSlave
from auv_cosim.vehicle.experiments import AUV_EXPERIMENT
from auv_cosim.vehicle import nps_auv2
from auv_cosim.vehicle.planes import diving_matrices

A_DEFAULT, B_DEFAULT = diving_matrices()  # default nominal model: the AUV diving plane at design speed
KX_DEFAULT = (-5.4646292304, -8.55859747896, -2.17697250359)  # diving design (12 digits), see the docstring
KI_DEFAULT = -0.1745  # diving design; |Ki| = sqrt(q_i / r) = u_max / (e_max T_i) = 0.349 / (0.2 * 10)
OUTPUTS = {
    "u": "control u = u_ff + u_fb (clamped to +-u_limit if u_saturation), held until the next sample",
    "u_ff": "feedforward b.(dx_r - A x_r) / (b.b) of the nominal model: exact on a nominal trajectory",
    "u_fb": "feedback -Kx (x - x_r) - Ki xi",
    "xi": "integral of the tracked output error x3 - x_r3 (frozen while u_saturation clamps and it would wind up)",
}


def model(p):
    """The LQI law of the parameters p (ValueError if B.B is zero or not finite)."""
    a = tuple(tuple(p[f"A{i}{j}"] for j in (1, 2, 3)) for i in (1, 2, 3))
    return LqiLaw(a, (p["B1"], p["B2"], p["B3"]), (p["Kx1"], p["Kx2"], p["Kx3"]), p["Ki"],
                  p["u_limit"] if p["u_saturation"] else None)


DIVING_GAIN_UNITS = ("rad per rad/s of q", "rad per rad of theta", "rad per m of z")  # examples of Kx1..Kx3 units

FMU = FmuDescription(
    "LqiController", "LQI baseline: linear state feedback with integral action and model feedforward, "
                     "u = u_ff - Kx (x - x_r) - Ki int (x3 - x_r3), conditional-integration anti-windup",
    "controller",
    tuple(real_parameter(f"A{i + 1}{j + 1}", A_DEFAULT[i][j], "1",
                         f"nominal model A[{i + 1},{j + 1}] ({PLANT_UNITS}); default: AUV diving plane")
          for i in range(3) for j in range(3))
    + tuple(real_parameter(f"B{i + 1}", B_DEFAULT[i], "1", f"nominal input matrix B[{i + 1}]") for i in range(3))
    + tuple(real_parameter(f"Kx{i + 1}", KX_DEFAULT[i], "1", f"state feedback gain on x{i + 1} - x_r{i + 1}, "
                           f"plane-agnostic: input units per unit of x{i + 1} (diving plane: {DIVING_GAIN_UNITS[i]}); "
                           "default: LQI design of the AUV diving plane")
            for i in range(3))
    + (real_parameter("Ki", KI_DEFAULT, "1/s", "integral gain on xi (input units per unit of x3 and second); "
                      "default: LQI design of the AUV diving plane"),
       boolean_parameter("u_saturation", False, "clamp u to +-u_limit, with conditional integration of xi"),
       real_parameter("u_limit", nps_auv2.FIN_LIMIT, "1", "output limit when u_saturation (default: the NPS AUV II "
                      "fin limit in rad)", positive))
    + plane_input_variables(3)
    + tuple(real_output(name, 0.0, "1", text) for name, text in OUTPUTS.items()),
    model, experiment=AUV_EXPERIMENT)


class LqiController(ModelSlave):
    """u = u_ff - Kx (x - x_r) - Ki xi, xi' = x3 - x_r3, optionally clamped with conditional integration."""

    fmu = FMU
