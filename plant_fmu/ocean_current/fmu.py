"""OceanCurrent FMU: matched current disturbances of eqs. (49)-(51) for both planes, and the water velocity
(Vc, beta_c, wc) for a plant that takes the current as moving water (NpsAuv)."""
import math

from auv_cosim.fmi.checks import non_negative, non_negative_integer, positive
from auv_cosim.fmi.description import FmuDescription, integer_parameter, real_output, real_parameter, string_parameter
from auv_cosim.fmi.slave import ModelSlave
from auv_cosim.vehicle.experiments import AUV_EXPERIMENT
from auv_cosim.plant_fmu.ocean_current.model import (PROFILE_NAMES, WATER_PROFILE_NAMES, CurrentModel, current_profile, water_profile)

PLANES = (("y", "steering"), ("z", "diving"))
SINE_KEYS = ("bias", "amplitude", "omega", "phase")
GAUSS_MARKOV_KEYS = ("gm_mean", "gm_std", "gm_time_constant", "gm_limit", "gm_sample_time")
WATER_KEYS = ("mean", "amplitude", "omega", "phase", "std", "time_constant", "limit")
# The physical channels: output, unit, text, and the defaults of profile, mean, amplitude, omega, phase, std,
# time_constant, limit. Realistic: a 0.5 m/s current (typical ocean currents 0.1-1 m/s) flowing east, across a
# vehicle heading north; a Gauss-Markov speed within 0.1-0.9 m/s and direction within +-0.5 rad; no vertical flow.
EAST = math.pi / 2
WATER_CHANNELS = (
    ("Vc", "m/s", "current speed (the water flows at Vc towards beta_c; negative: towards beta_c + pi)",
     ("constant", 0.5, 0.2, 0.05, 0.0, 0.1, 60.0, 0.4)),
    ("beta_c", "rad", "current direction (where the water flows towards, from north, NED)",
     ("constant", EAST, 0.2, 0.05, 0.0, 0.2, 120.0, 0.5)),
    ("wc", "m/s", "vertical water velocity (positive down, NED)", ("none", 0.0, 0.05, 0.05, 0.0, 0.02, 60.0, 0.05)),
)
WATER_SEED_OFFSET = 2  # the Gauss-Markov processes of Vc, beta_c, wc draw with seed + 2, + 3, + 4


def model(p):
    """d_y from profile_y, d_z from profile_z (Gauss-Markov seeds seed, seed + 1); then Vc, beta_c, wc."""
    planes = (current_profile(p[f"profile_{plane}"], seed=p["seed"] + offset,
                              **{key: p[f"{key}_{plane}"] for key in SINE_KEYS},
                              **{key: p[key] for key in GAUSS_MARKOV_KEYS})
              for offset, (plane, _) in enumerate(PLANES))
    water = (water_profile(p[f"{name}_profile"], sample_time=p["gm_sample_time"], seed=p["seed"] + offset,
                           **{key: p[f"{name}_{key}"] for key in WATER_KEYS})
             for offset, (name, _, _, _) in enumerate(WATER_CHANNELS, start=WATER_SEED_OFFSET))
    return CurrentModel((*planes, *water))


def _plane_parameters(plane, text):
    names = ", ".join(sorted(PROFILE_NAMES))
    return (string_parameter(f"profile_{plane}", "slow", f"{text} profile: one of {names} (slow: eq. 49, fast1: "
                             "eq. 50, fast2: eq. 51, benchmark_fast: 5 sin(1.2 t))", PROFILE_NAMES),
            real_parameter(f"bias_{plane}", 0.0, "rad", f"{text} 'sine' profile: bias"),
            real_parameter(f"amplitude_{plane}", 1.0, "rad", f"{text} 'sine' profile: amplitude"),
            real_parameter(f"omega_{plane}", 0.2, "rad/s", f"{text} 'sine' profile: angular frequency"),
            real_parameter(f"phase_{plane}", 0.0, "rad", f"{text} 'sine' profile: phase"))


def _water_parameters(name, unit, text, defaults):
    profile, mean, amplitude, omega, phase, std, time_constant, limit = defaults
    names = ", ".join(sorted(WATER_PROFILE_NAMES))
    return (string_parameter(f"{name}_profile", profile, f"{text}: one of {names} (constant: {name}_mean; a paper "
                             f"profile: its formula read in {unit}, see plant_fmu/ocean_current/model.py)", WATER_PROFILE_NAMES),
            real_parameter(f"{name}_mean", mean, unit, f"{name}: value of 'constant', bias of 'sine', mean of "
                                                       "'gauss_markov'"),
            real_parameter(f"{name}_amplitude", amplitude, unit, f"{name} 'sine' profile: amplitude"),
            real_parameter(f"{name}_omega", omega, "rad/s", f"{name} 'sine' profile: angular frequency"),
            real_parameter(f"{name}_phase", phase, "rad", f"{name} 'sine' profile: phase"),
            real_parameter(f"{name}_std", std, unit, f"{name} 'gauss_markov' profile: stationary standard deviation",
                           non_negative),
            real_parameter(f"{name}_time_constant", time_constant, "s", f"{name} 'gauss_markov' profile: correlation "
                                                                        "time", positive),
            real_parameter(f"{name}_limit", limit, unit, f"{name} 'gauss_markov' profile: saturation of the random "
                                                         "part (the value stays within mean +- limit)", positive))


FMU = FmuDescription(
    "OceanCurrent", "Ocean-current generator: the paper's lumped, matched disturbances (eqs. 49-51), one output per "
                    "plane in input units, and the water velocity Vc, beta_c, wc", "source",
    _plane_parameters("y", "steering") + _plane_parameters("z", "diving")
    + (real_parameter("gm_mean", 0.0, "rad", "'gauss_markov' profile: mean current"),
       real_parameter("gm_std", 0.1, "rad", "'gauss_markov' profile: stationary standard deviation", non_negative),
       real_parameter("gm_time_constant", 20.0, "s", "'gauss_markov' profile: correlation time", positive),
       real_parameter("gm_limit", 0.5, "rad", "'gauss_markov' profile: saturation of the random part", positive),
       real_parameter("gm_sample_time", 0.1, "s", "'gauss_markov' profile: sample period of the process", positive),
       integer_parameter("seed", 1, "'gauss_markov' profile: random seed (the diving plane uses seed + 1; Vc, "
                                     "beta_c, wc seed + 2, + 3, + 4)", non_negative_integer))
    + tuple(parameter for channel in WATER_CHANNELS for parameter in _water_parameters(*channel))
    + (real_output("d_y", 0.0, "rad", "steering-plane disturbance d_y at the end of the step"),
       real_output("d_z", 0.0, "rad", "diving-plane disturbance d_z at the end of the step"))
    + tuple(real_output(name, 0.0, unit, f"{text} at the end of the step") for name, unit, text, _ in WATER_CHANNELS),
    model, experiment=AUV_EXPERIMENT)


# The ports as OSP interface-specification variable groups (ssp/osp.py writes them as
# OceanCurrent_OspModelDescription.xml): the planes' matched disturbances (in fin units, no OSP-IS quantity) as a
# Generic group that AuvPlant's "plane_disturbances" mirrors, and the water's velocity (speed, direction, vertical
# speed) as a Generic group of its quantities that NpsAuv's "water_current" mirrors.
OSP_VARIABLE_GROUPS = (
    ("Generic", "plane_disturbances", ("d_y", "d_z")),
    ("Generic", "water_current", (("LinearVelocity", "current_speed", ("Vc",)),
                                  ("AngularDisplacement", "current_direction", ("beta_c",)),
                                  ("LinearVelocity", "vertical_current_speed", ("wc",)))),
)


class OceanCurrent(ModelSlave):
    """d_y(t), d_z(t): a paper profile, a general sinusoid, a Gauss-Markov current, or none; Vc, beta_c, wc."""

    fmu = FMU
