"""AuvPlant FMU: NPS AUV II steering and diving planes, eqs. (2)-(5), (40)-(47)."""
from auv_cosim.vehicle.paper_gains import SURFACE_Y, SURFACE_Z
from auv_cosim.fmi.checks import non_negative, non_negative_integer, one_of, open_interval, positive
from auv_cosim.fmi.description import (FmuDescription, boolean_parameter, integer_parameter, real_input,
                                       real_output, real_parameter)
from auv_cosim.fmi.slave import ModelSlave
from auv_cosim.vehicle import nps_auv2
from auv_cosim.vehicle.experiments import AUV_EXPERIMENT
from auv_cosim.vehicle.nps_auv2 import FIN_RATE_LIMIT, FIN_TIME_CONSTANT
from auv_cosim.plant_fmu.auv_plant.model import AuvPlanesModel, auv_planes

STATES = {
    "v": ("m/s", "sway velocity"), "r": ("rad/s", "yaw rate"), "psi": ("rad", "heading"),
    "q": ("rad/s", "pitch rate"), "theta": ("rad", "pitch angle"),
    "z": ("m", "vertical position: positive up if depth_sign = 1, depth positive down if -1"),
}


def model(p):
    steering, diving = auv_planes(
        u0=p["u0"], rho=p["rho"], depth_sign=p["depth_sign"], uncertainty=p["uncertainty"],
        seed=p["uncertainty_seed"], surface_y=(p["S_y1"], p["S_y2"], p["S_y3"]),
        surface_z=(p["S_z1"], p["S_z2"], p["S_z3"]), x0_y=(p["v_0"], p["r_0"], p["psi_0"]),
        x0_z=(p["q_0"], p["theta_0"], p["z_0"]),
        fin_limit=p["fin_limit"] if p["fin_saturation"] or p["fin_actuator"] else None,
        fin_dynamics=(p["fin_rate_limit"], p["fin_time_constant"]) if p["fin_actuator"] else None)
    return AuvPlanesModel(steering, diving)


def _lumped(plane, surface, fin, d):
    return (f"true lumped uncertainty of the {plane} plane (S_{surface} b_{surface})^-1 S_{surface} (dA x + db {fin}) "
            f"+ {d}, with x and the {fin} angle at the end of the step and {d} held over it (at initialisation: as "
            f"set so far); {fin} is the angle the plant has (with fin_actuator: the actuator's, so e leaves out the "
            f"actuator's error angle - command)")


def _applied(fin):
    return (f"{fin} angle applied over the last step: its exact mean over the step, the input of the plane's "
            f"zero-order-hold map (the command, clamped if fin_saturation, when fin_actuator is off; at "
            f"initialisation: the initial angle)")


def _saturated(fin):
    return (f"1.0 while the {fin} deflection limit binds, else 0.0 (a Real flag): the command held over the last "
            f"step is at or beyond +-fin_limit, so the clamp acts or the actuator drives the fin into its stop; "
            f"always 0.0 without fin_saturation or fin_actuator")


FMU = FmuDescription(
    "AuvPlant", "NPS AUV II linearised steering (v r psi, rudder) and diving (q theta z, stern plane) planes with "
                "parametric uncertainty, exact zero-order-hold integration", "plant",
    (real_parameter("u0", nps_auv2.DESIGN_SPEED, "m/s", "constant surge speed u0", positive),
     real_parameter("rho", nps_auv2.RHO, "kg/m3", "water density", positive),
     integer_parameter("depth_sign", 1, "z' = depth_sign * u0 * theta: +1 z positive up (stable with the paper's "
                                        "S_z), -1 NED depth positive down", one_of(1, -1)),
     real_parameter("uncertainty", 0.0, "1", "parametric uncertainty p: plant hydrodynamic coefficients scaled by "
                                             "(1 + p); nominal model unchanged", open_interval(-1.0, 1.0)),
     integer_parameter("uncertainty_seed", 0, "0: every coefficient scaled by (1 + p); > 0: each by (1 + p U(-1, 1)) "
                                              "drawn with this seed", non_negative_integer),
     boolean_parameter("fin_saturation", False, "clamp rudder and stern plane to +-fin_limit (the clamp alone; "
                                                "no effect when fin_actuator is on, which has the clamp)"),
     real_parameter("fin_limit", nps_auv2.FIN_LIMIT, "rad", "fin deflection limit when saturated or with the "
                                                           "actuator", positive),
     boolean_parameter("fin_actuator", False, "fin servo per fin: first-order lag fin_time_constant -> rate limit "
                                              "fin_rate_limit -> stops at +-fin_limit, integrated exactly; fins "
                                              "start at 0 rad (off: the command as is, or clamped)"),
     real_parameter("fin_rate_limit", FIN_RATE_LIMIT, "rad/s", "fin slew-rate limit with fin_actuator (default "
                    "30 deg/s, a common AUV fin-servo figure; binds while |command - angle| > fin_rate_limit * "
                    "fin_time_constant, so a large value leaves the lag alone)", positive),
     real_parameter("fin_time_constant", FIN_TIME_CONSTANT, "s", "fin lag time constant with fin_actuator, 0 = "
                    "no lag (default: Fossen's REMUS 100 model)", non_negative))
    + tuple(real_parameter(f"S_{plane}{i}", value, "1", f"sliding surface S_{plane}[{i}], used only to project the "
                           f"model mismatch into the output e_{plane}")
            for plane, surface in (("y", SURFACE_Y), ("z", SURFACE_Z)) for i, value in enumerate(surface, start=1))
    + tuple(real_parameter(f"{name}_0", 0.0, unit, f"initial {text}") for name, (unit, text) in STATES.items())
    + (real_input("delta_r", 0.0, "rad", "rudder command delta_r, held over the step"),
       real_input("delta_s", 0.0, "rad", "stern plane command delta_s, held over the step"),
       real_input("d_y", 0.0, "rad", "matched steering disturbance, in rudder units: plant sees b_y (delta_r + d_y)"),
       real_input("d_z", 0.0, "rad", "matched diving disturbance, in stern plane units: plant sees b_z (delta_s + d_z)"))
    + tuple(real_output(name, 0.0, unit, text) for name, (unit, text) in STATES.items())
    + (real_output("e_y", 0.0, "rad", _lumped("steering", "y", "delta_r", "d_y")),
       real_output("e_z", 0.0, "rad", _lumped("diving", "z", "delta_s", "d_z")),
       real_output("delta_r_applied", 0.0, "rad", _applied("rudder")),
       real_output("delta_s_applied", 0.0, "rad", _applied("stern plane")),
       real_output("delta_r_saturated", 0.0, "1", _saturated("rudder")),
       real_output("delta_s_saturated", 0.0, "1", _saturated("stern plane"))),
    model, experiment=AUV_EXPERIMENT)


# The ports as OSP interface-specification variable groups (ssp/osp.py writes them as
# AuvPlant_OspModelDescription.xml): each plane's states by physical quantity, the fin commands and the fin angles
# applied as angular displacements, and the matched disturbances (in fin units) as a Generic group, the same as
# OceanCurrent's "plane_disturbances", so a VariableGroupConnection joins the two.
OSP_VARIABLE_GROUPS = (
    ("Generic", "steering_state", (("LinearVelocity", "sway_velocity", ("v",)),
                                   ("AngularVelocity", "yaw_rate", ("r",)),
                                   ("AngularDisplacement", "heading", ("psi",)))),
    ("Generic", "diving_state", (("AngularVelocity", "pitch_rate", ("q",)),
                                 ("AngularDisplacement", "pitch", ("theta",)),
                                 ("LinearDisplacement", "vertical_position", ("z",)))),
    ("AngularDisplacement", "rudder_command", ("delta_r",)),
    ("AngularDisplacement", "stern_plane_command", ("delta_s",)),
    ("AngularDisplacement", "rudder_applied", ("delta_r_applied",)),
    ("AngularDisplacement", "stern_plane_applied", ("delta_s_applied",)),
    ("Generic", "plane_disturbances", ("d_y", "d_z")),
)


class AuvPlant(ModelSlave):
    """Both linearised planes with parametric uncertainty, matched currents and fin limits."""

    fmu = FMU
