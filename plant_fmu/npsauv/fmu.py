"""NpsAuv FMU: the nonlinear 6-DOF NPS AUV II of MSS npsauv.m (2019), with the current as moving water.

Wiring like AuvPlant: the steering controller's x1..x3 take PLANE_OUTPUTS["steering"] = (v, r, psi) and
the diving controller's take PLANE_OUTPUTS["diving"] = (q, theta, z_up), z_up = -z being the vertical
position positive up that the controllers and the Reference FMU (depth_sign = 1) use; the rudder command
goes to delta_r, the stern plane's to delta_s, and the OceanCurrent FMU's Vc, beta_c, wc to the inputs
of the same names.
"""
from auv_cosim.fmi.checks import finite, non_negative, non_negative_integer, open_interval, positive
from auv_cosim.fmi.description import (FmuDescription, boolean_parameter, integer_parameter, real_input, real_output,
                                       real_parameter, string_parameter)
from auv_cosim.fmi.slave import ModelSlave
from auv_cosim.plant_fmu.npsauv import model as npsauv
from auv_cosim.vehicle.experiments import AUV_EXPERIMENT
from auv_cosim.vehicle.nps_auv2 import FIN_RATE_LIMIT, FIN_TIME_CONSTANT

PLANE_OUTPUTS = {"steering": ("v", "r", "psi"), "diving": ("q", "theta", "z_up")}

STATES = {
    "u": ("m/s", "surge velocity over ground, BODY"), "v": ("m/s", "sway velocity over ground, BODY"),
    "w": ("m/s", "heave velocity over ground, BODY (+ down)"), "p": ("rad/s", "roll rate"),
    "q": ("rad/s", "pitch rate"), "r": ("rad/s", "yaw rate"),
    "x": ("m", "north position (NED)"), "y": ("m", "east position (NED)"), "z": ("m", "depth, NED z positive down"),
    "phi": ("rad", "roll angle (zyx Euler)"), "theta": ("rad", "pitch angle (zyx Euler, + nose up)"),
    "psi": ("rad", "heading (zyx Euler), not wrapped"),
}
FINS = {
    "delta_r": "rudder", "delta_s": "port and starboard stern planes", "delta_b": "top and bottom bow planes",
    "delta_bp": "port bow plane", "delta_bs": "starboard bow plane",
}
AXES = {"X": "surge force", "Y": "sway force", "Z": "heave force", "K": "roll moment", "M": "pitch moment",
        "N": "yaw moment"}


def model(p):
    """The vehicle of the parameters: coefficients scaled by the uncertainty factors, then the plant model."""
    factors = npsauv.uncertainty_factors(p["uncertainty"], p["uncertainty_seed"])
    coefficients = {name: p[name] * factors[name] for name in npsauv.COEFFICIENTS}
    dynamics = npsauv.NpsAuvDynamics(coefficients, p["rho"], p["variant"], (p["Cdy"], p["Cdz"], p["Hx"], p["Bx"]),
                                     p["Cd0"])
    return npsauv.NpsAuvModel(dynamics, [p[f"{name}_0"] for name in STATES], p["internal_step"],
                              p["fin_limit"] if p["fin_saturation"] or p["fin_actuator"] else None, p["n_max"],
                              (p["fin_rate_limit"], p["fin_time_constant"]) if p["fin_actuator"] else None)


def _coefficient(name, value):
    note = {"Muq": " (Mq')", "Muw": " (Mw')"}.get(name, "")
    propeller = " times the propeller factor eps" if name.endswith("n") else ""
    return real_parameter(name, value, "1", f"{AXES[name[0]]} derivative {name}{note}{propeller}, Healey-Lienard "
                          "primed (non-dimensional); default: MSS npsauv.m of 2019", finite)


FMU = FmuDescription(
    "NpsAuv", "NPS AUV II nonlinear 6-DOF (MSS npsauv.m 2019, corrected cross-flow drag by default), the current "
              "as moving water, fixed-step RK4", "plant",
    (string_parameter("variant", "corrected", "'corrected': exact M^-1 and consistent cross-flow drag (default); "
                      "'mss2019': the 2019 file term by term (rounded M^-1, its drag), for regression",
                      npsauv.VARIANTS),
     real_parameter("internal_step", 0.01, "s", "RK4 step: each communication step h takes ceil(h / internal_step) "
                                                "equal substeps (at most 10000)", positive),
     real_parameter("uncertainty", 0.0, "1", "parametric uncertainty p: every hydrodynamic derivative scaled by "
                                             "(1 + p)", open_interval(-1.0, 1.0)),
     integer_parameter("uncertainty_seed", 0, "0: every derivative scaled by (1 + p); > 0: each by (1 + p U(-1, 1)) "
                                              "drawn with this seed", non_negative_integer),
     boolean_parameter("fin_saturation", False, "clamp every fin to +-fin_limit (the clamp alone, as the 2019 file "
                                                "always does; no effect when fin_actuator is on, which has the clamp)"),
     real_parameter("fin_limit", npsauv.FIN_LIMIT, "rad", "fin deflection limit (20 deg) when saturated or with the "
                                                         "actuator", positive),
     boolean_parameter("fin_actuator", False, "fin servo per fin, as AuvPlant's: first-order lag fin_time_constant "
                                              "-> rate limit fin_rate_limit -> stops at +-fin_limit, its exact mean "
                                              "angle over each RK4 substep driving it; fins start at 0 rad (off: the "
                                              "command as is, or clamped)"),
     real_parameter("fin_rate_limit", FIN_RATE_LIMIT, "rad/s", "fin slew-rate limit with fin_actuator (30 deg/s)",
                    positive),
     real_parameter("fin_time_constant", FIN_TIME_CONSTANT, "s", "fin lag time constant with fin_actuator, 0 = no "
                                                                 "lag", non_negative),
     real_parameter("n_max", npsauv.N_MAX, "rad/s", "propeller shaft speed limit, always applied (1500 rpm)",
                    positive),
     real_parameter("rho", npsauv.RHO, "kg/m3", "water density (scales every hydrodynamic force)", positive),
     real_parameter("Cd0", npsauv.CD0, "1", "surge drag and propeller coefficient Cd0: Xprop = Cd0 (|eta| eta - 1)",
                    non_negative),
     real_parameter("Cdy", npsauv.CDY, "1", "sway cross-flow drag coefficient ('corrected' only; 'mss2019' uses the "
                                            "file's 0.5*0.6)", non_negative),
     real_parameter("Cdz", npsauv.CDZ, "1", "heave cross-flow drag coefficient ('corrected' only; 'mss2019' uses the "
                                            "file's 0.6)", non_negative),
     real_parameter("Hx", npsauv.HULL_HEIGHT, "m", "average hull height, sway drag weight Cdy Hx ('corrected' only)",
                    non_negative),
     real_parameter("Bx", npsauv.HULL_BREADTH, "m", "average hull breadth, heave drag weight Cdz Bx ('corrected' "
                                                    "only)", non_negative))
    + tuple(_coefficient(name, value) for name, value in npsauv.COEFFICIENTS.items())
    + tuple(real_parameter(f"{name}_0", npsauv.DESIGN_SPEED if name == "u" else 0.0, unit, f"initial {text}")
            for name, (unit, text) in STATES.items())
    + tuple(real_input(name, 0.0, "rad", f"{text} deflection command, held over the step")
            for name, text in FINS.items())
    + (real_input("n", npsauv.TRIM_SPEED, "rad/s", "propeller shaft speed, held over the step; default the trim "
                                                   "152.4 rad/s = 1455.31 rpm (eta = 1 at u = 1.8288 m/s)"),
       real_input("Vc", 0.0, "m/s", "current speed: the water moves at Vc towards beta_c (constant in NED over the "
                                    "step)"),
       real_input("beta_c", 0.0, "rad", "direction the current flows towards, from north, in NED"),
       real_input("wc", 0.0, "m/s", "vertical water velocity, positive down (NED)"))
    + tuple(real_output(name, 0.0, unit, text) for name, (unit, text) in STATES.items())
    + (real_output("z_up", 0.0, "m", "vertical position positive up, -z: the diving plane's x3 as the controllers "
                                     "expect (AuvPlant's z with depth_sign = 1)"),
       real_output("u_r", 0.0, "m/s", "surge velocity relative to the water, u - u_c, BODY"),
       real_output("v_r", 0.0, "m/s", "sway velocity relative to the water, v - v_c, BODY"),
       real_output("w_r", 0.0, "m/s", "heave velocity relative to the water, w - w_c, BODY"))
    + tuple(real_output(f"{name}_applied", 0.0, "rad", f"{text} angle applied over the last step: the command (clamped "
                        "if fin_saturation), or with fin_actuator its exact mean over the step (at initialisation: "
                        "the initial angle, 0)") for name, text in FINS.items())
    + (real_output("n_applied", 0.0, "rad/s", "propeller shaft speed applied over the last step (clamped to "
                                              "+-n_max)"),)
    + tuple(real_output(f"{name}_saturated", 0.0, "1", f"1.0 while the {text} deflection limit binds (the command "
                        "held over the last step at or beyond +-fin_limit), else 0.0 (a Real flag); always 0.0 "
                        "without fin_saturation or fin_actuator") for name, text in FINS.items()),
    model, experiment=AUV_EXPERIMENT)


# The ports as OSP interface-specification variable groups (ssp/osp.py writes them as
# NpsAuv_OspModelDescription.xml): the body velocities and rates, the NED position and the Euler angles, each
# fin's command and applied angle, the propeller's shaft speed, and the water current as a Generic group of its
# quantities that OceanCurrent's "water_current" mirrors.
OSP_VARIABLE_GROUPS = (
    ("LinearVelocity", "body_velocity", ("u", "v", "w")),
    ("AngularVelocity", "body_rates", ("p", "q", "r")),
    ("LinearDisplacement", "position_ned", ("x", "y", "z")),
    ("AngularDisplacement", "euler_angles", ("phi", "theta", "psi")),
    ("LinearVelocity", "velocity_through_water", ("u_r", "v_r", "w_r")),
    ("LinearDisplacement", "vertical_position_up", ("z_up",)),
    *(("AngularDisplacement", f"{name}_command", (name,)) for name in FINS),
    *(("AngularDisplacement", f"{name}_applied", (f"{name}_applied",)) for name in FINS),
    ("ShaftSpeed", "propeller_command", ("n",)),
    ("ShaftSpeed", "propeller_applied", ("n_applied",)),
    ("Generic", "water_current", (("LinearVelocity", "current_speed", ("Vc",)),
                                  ("AngularDisplacement", "current_direction", ("beta_c",)),
                                  ("LinearVelocity", "vertical_current_speed", ("wc",)))),
)


class NpsAuv(ModelSlave):
    """The nonlinear 6-DOF NPS AUV II, the water-relative velocity in every hydrodynamic term."""

    fmu = FMU
