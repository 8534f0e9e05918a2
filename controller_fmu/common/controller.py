"""What a controller is: the contract of every control law, whatever its structure.

A controller is a component model (auv_cosim.fmi.description) of one plane of order n:
- inputs, in this order: the plant state x1..xn, the reference state x_r1..x_rn and
  its time derivative dx_r1..dx_rn (all sampled at the same communication point);
- outputs: the command ``u`` first, then any diagnostics of the law (a sliding
  variable, an estimate, an integral state, ...);
- ``sample(inputs)``: the outputs for the sampled inputs; the command holds until
  the next sample (zero-order hold, no direct feedthrough across a step);
- ``advance(h)``: move the law's internal states (integrators, observers) over the
  step of length h that follows the last sample;
- ``save()`` / ``restore(state)``: the law's complete internal state.
A communication step is advance(h) with the previous sample, then sample(inputs):
the law sees the plant state at the end of the step. Nothing here assumes sliding
mode, an observer, or a particular design.

Units: a controller is generic, so its plane inputs (and its command, declared by each law)
have the dimensionless unit "1", which the SSP reader takes as generic
(auv_cosim.ssp_format.units): in a system, each connector of a controller says the unit of the
plant or reference variable it is joined to (on the diving plane x1 rad/s, x2 rad, x3 m,
u rad), as auv_cosim.ssp.writer writes them, and the reader checks the connection with that
unit and converts nothing (factor 1, offset 0).
"""
from auv_cosim.fmi.description import real_input


class Controller:
    """Base of the control laws: start and step from sample and advance (see the module docstring)."""

    def sample(self, inputs):
        raise NotImplementedError

    def advance(self, h):
        raise NotImplementedError

    def save(self):
        raise NotImplementedError

    def restore(self, state):
        raise NotImplementedError

    def start(self, t0, inputs):
        return self.sample(inputs)

    def step(self, t, h, inputs):
        self.advance(h)
        return self.sample(inputs)


PLANT_UNITS = ("plane-agnostic: units of the plant's state and input "
               "(e.g. q [rad/s], theta [rad], z [m], delta_s [rad] on the diving plane)")
INPUT_TEXTS = {"x": f"plant state x{{i}}, {PLANT_UNITS}", "x_r": "reference state x_r{i}",
               "dx_r": "time derivative of x_r{i}"}


def plane_inputs(order):
    """The controller input names of a plane of the given order: x1..xn, x_r1..x_rn, dx_r1..dx_rn."""
    return tuple(f"{prefix}{i}" for prefix in ("x", "x_r", "dx_r") for i in range(1, order + 1))


def plane_input_variables(order):
    """The inputs of a controller FMU of that order, as FMU variables (plane-agnostic: the generic unit "1",
    which a system's connectors replace by the units of the plant they are joined to; see the module docstring)."""
    return tuple(real_input(f"{prefix}{i}", 0.0, "1", INPUT_TEXTS[prefix].format(i=i))
                 for prefix in INPUT_TEXTS for i in range(1, order + 1))
