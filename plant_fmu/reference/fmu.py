"""Reference FMU: x_r and dx_r/dt of the steering and diving planes."""
from auv_cosim.fmi.checks import finite, non_negative, one_of, positive
from auv_cosim.fmi.description import FmuDescription, integer_parameter, real_output, real_parameter, string_parameter
from auv_cosim.fmi.slave import ModelSlave
from auv_cosim.vehicle.experiments import AUV_EXPERIMENT
from auv_cosim.vehicle import nps_auv2
from auv_cosim.vehicle.planes import steering_matrices
from auv_cosim.plant_fmu.reference.model import (MAX_RECENT_SWITCHES, SETTLED, SHORTEST_PERIOD, SIGNAL_MODES, ReferenceModel, Signal, SwayDynamics)

SIGNAL_PARAMETERS = (  # name, unit ("" the signal's, "/s", "/s2" the signal's per s, s^2; else as given), check, text
    ("offset", "", finite, "offset"),
    ("amplitude", "", finite, "amplitude (of the steps or of the sine)"),
    ("start_time", "s", finite, "'steps', 'steps_limited': time of the first switch"),
    ("period", "s", non_negative, "'steps', 'steps_limited': time between switches (0: one step only; otherwise "
                                  "at least {shortest})"),
    ("tau", "s", positive, "'steps': time constant of the 1/(tau s + 1)^3 smoothing"),
    ("omega", "rad/s", finite, "'sine': angular frequency"),
    ("phase", "rad", finite, "'sine': phase"),
    ("rate_limit", "/s", positive, "'steps_limited': largest |rate| of a transition (default: {limits})"),
    ("acceleration_limit", "/s2", positive, "'steps_limited': largest |acceleration| of a transition"),
    ("jerk_time", "s", positive, "'steps_limited': time the acceleration takes to ramp to its limit, so the jerk "
                                 "limit is acceleration_limit / jerk_time"),
)
LIMITS_SOURCE = {  # where the defaults of the 'steps_limited' limits come from
    "heading": "0.05 rad/s, 0.005 rad/s2, jerk 0.0005 rad/s3: the peaks of the default heading sine 0.5 sin(0.1 t)",
    "depth": "0.2 m/s, 0.025 m/s2, jerk 0.025 m/s3: the limits of the 2 m depth steps of the design note "
             "fin-limited-design.md",
}
SHORTEST = {  # the shortest period > 0: MAX_RECENT_SWITCHES switches while the response settles; one transition
    "heading": f"{SHORTEST_PERIOD:g} max(tau, 1/|p|) for 'steps', max(T, (T + {SETTLED:g}/|p|) / "
               f"{MAX_RECENT_SWITCHES}) for 'steps_limited', p the pole of the sway response and T the duration of "
               "one transition",
    "depth": f"{SHORTEST_PERIOD:g} tau for 'steps', the duration of one transition for 'steps_limited'",
}
DEFAULTS = {
    "heading": {"mode": "sine", "offset": 0.0, "amplitude": 0.5, "start_time": 0.0, "period": 0.0,
                "tau": 1.0, "omega": 0.1, "phase": 0.0,
                "rate_limit": 0.05, "acceleration_limit": 0.005, "jerk_time": 10.0},  # LIMITS_SOURCE
    "depth": {"mode": "steps", "offset": 0.0, "amplitude": -2.0, "start_time": 10.0, "period": 40.0,
              "tau": 1.5, "omega": 0.0, "phase": 0.0,
              "rate_limit": 0.2, "acceleration_limit": 0.025, "jerk_time": 1.0},  # LIMITS_SOURCE
}
OUTPUTS = {
    "v_r": ("m/s", "reference sway velocity: the nominal sway response to the heading"),
    "r_r": ("rad/s", "reference yaw rate psi_r'"),
    "psi_r": ("rad", "reference heading"),
    "dv_r": ("m/s2", "d/dt v_r"), "dr_r": ("rad/s2", "d/dt r_r"), "dpsi_r": ("rad/s", "d/dt psi_r"),
    "q_r": ("rad/s", "reference pitch rate theta_r'"), "theta_r": ("rad", "reference pitch z_r'/(depth_sign u0)"),
    "z_r": ("m", "reference vertical position (same sign convention as the plant's z)"),
    "dq_r": ("rad/s2", "d/dt q_r"), "dtheta_r": ("rad/s", "d/dt theta_r"), "dz_r": ("m/s", "d/dt z_r"),
}


def model(p):
    try:
        sway = SwayDynamics(*steering_matrices(p["u0"], p["rho"]))
    except (ValueError, OverflowError) as error:
        raise ValueError(f"u0 = {p['u0']!r}, rho = {p['rho']!r}: {error}") from None
    heading, depth = (Signal(p[f"{signal}_mode"], name=signal,
                             **{key: p[f"{signal}_{key}"] for key, _, _, _ in SIGNAL_PARAMETERS})
                      for signal in ("heading", "depth"))
    sway.check_heading(heading)
    return ReferenceModel(heading, depth, sway, p["u0"], p["depth_sign"])


def _unit(own_unit, unit):
    """The unit of a signal parameter: the signal's unit, the signal's per s or s^2, or its own."""
    return unit + own_unit if own_unit in ("", "/s", "/s2") else own_unit


def _signal_parameters(signal, unit):
    defaults = DEFAULTS[signal]
    return (string_parameter(f"{signal}_mode", defaults["mode"],
                             f"{signal} signal: one of {', '.join(sorted(SIGNAL_MODES))}", SIGNAL_MODES),) + tuple(
        real_parameter(f"{signal}_{key}", defaults[key], _unit(own_unit, unit),
                       f"{signal} {text}".format(shortest=SHORTEST[signal], limits=LIMITS_SOURCE[signal]), check)
        for key, own_unit, check, text in SIGNAL_PARAMETERS)


FMU = FmuDescription(
    "Reference", "Reference trajectories of the AUV planes: x_r = [v r psi]_r, [q theta z]_r and their time "
                 "derivatives, from a heading and a depth signal (constant, smoothed steps, sine, or steps "
                 "within rate, acceleration and jerk limits)", "source",
    (real_parameter("u0", nps_auv2.DESIGN_SPEED, "m/s", "surge speed u0 (as in the plant)", positive),
     real_parameter("rho", nps_auv2.RHO, "kg/m3", "water density (as in the plant): nominal sway dynamics", positive),
     integer_parameter("depth_sign", 1, "+1 z positive up, -1 NED depth (as in the plant)", one_of(1, -1)))
    + _signal_parameters("heading", "rad") + _signal_parameters("depth", "m")
    + tuple(real_output(name, 0.0, unit, text) for name, (unit, text) in OUTPUTS.items()),
    model, experiment=AUV_EXPERIMENT)


class Reference(ModelSlave):
    """Heading and depth references, kinematically consistent with the linearised planes."""

    fmu = FMU
