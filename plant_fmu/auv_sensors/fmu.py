"""AuvSensors FMU: the six plane states the controllers read (v, r, psi; q, theta, z), each measured by its own
channel with white noise, a bias random walk, quantisation, a latency in base steps and its own sample period."""
from auv_cosim.fmi.checks import finite, non_negative, non_negative_integer, positive
from auv_cosim.fmi.description import FmuDescription, integer_parameter, real_input, real_output, real_parameter
from auv_cosim.fmi.slave import ModelSlave
from auv_cosim.vehicle.experiments import AUV_EXPERIMENT
from auv_cosim.plant_fmu.auv_sensors.model import (CHANNELS, MAX_LATENCY_STEPS, SAMPLE_PERIOD, SETTINGS,
                                                   auv_sensors)


def model(p):
    """The channels of CHANNELS with their parameters <channel>_<setting>; channel i seeded with seed + i."""
    return auv_sensors({name: {key: p[f"{name}_{key}"] for key in SETTINGS} for name, *_ in CHANNELS}, p["seed"])


def _channel_parameters(name, unit, walk_unit, text, noise_std):
    return (
        real_parameter(f"{name}_noise_std", noise_std, unit, f"{text}: standard deviation of the white noise, one "
                       "draw per sample", non_negative),
        real_parameter(f"{name}_bias_0", 0.0, unit, f"{text}: bias at the start time", finite),
        real_parameter(f"{name}_bias_walk", 0.0, walk_unit, f"{text}: bias random walk, the standard deviation of "
                       "the bias after 1 s (it grows as sqrt(t); 0: a constant bias)", non_negative),
        real_parameter(f"{name}_resolution", 0.0, unit, f"{text}: quantisation step, the output a whole multiple "
                       "of it (rounded half to even; 0: none)", non_negative),
        integer_parameter(f"{name}_latency", 0, f"{text}: latency in base steps (the step the FMU is called with), "
                          f"0 to {MAX_LATENCY_STEPS}: a sample reaches the output that many steps after it is "
                          "taken", non_negative_integer),
        real_parameter(f"{name}_sample_period", SAMPLE_PERIOD, "s", f"{text}: sample period, a whole multiple of "
                       "the base step (refused otherwise at the first step); the output holds each sample",
                       positive),
    )


FMU = FmuDescription(
    "AuvSensors", "The AUV's sensors: sway velocity, yaw rate, heading, pitch rate, pitch and depth as the "
                  "controllers read them, each with white noise, a bias random walk, quantisation, a latency and "
                  "its own sample-and-hold rate", "sensor",
    tuple(parameter for channel in CHANNELS for parameter in _channel_parameters(*channel))
    + (integer_parameter("seed", 1, "random seed: channel i (v, r, psi, q, theta, z: i = 0..5) draws with seed + i",
                         non_negative_integer),)
    + tuple(real_input(name, 0.0, unit, f"true {text}, held over the step") for name, unit, _, text, _ in CHANNELS)
    + tuple(real_output(f"{name}_m", 0.0, unit, f"measured {text}: the sample that has reached the output, held")
            for name, unit, _, text, _ in CHANNELS),
    model, experiment=AUV_EXPERIMENT)


class AuvSensors(ModelSlave):
    """Six measured channels: noise, bias random walk, quantisation, latency, sample-and-hold."""

    fmu = FMU
