"""What a plant is: the contract of every plant model, whatever its equations.

A plant is a component model (auv_cosim.fmi.description) that integrates a state:
- ``states``: the names of its states, a subset of its outputs (e.g. ("x1", "x2", "x3"));
- inputs: commands and disturbances, held constant over a communication step;
- ``start(t0, inputs)``: the outputs of the initial state, with the inputs as set so far;
- ``step(t, h, inputs)``: integrate the state from t to t + h with the inputs held
  (zero-order hold), by a method whose accuracy the plant states in its docstring
  (exactly for a linear plant, or a fixed-step scheme of stated order), and return
  the outputs at t + h; any step size h > 0 is allowed;
- ``save()`` / ``restore(state)``: the complete internal state (states, held inputs,
  anything else it keeps), so that a restored plant continues bit for bit.
Nothing here assumes a linear plant, a number of states or any particular input.
"""


class Plant:
    """Base of the plant models: the contract above; subclasses implement every method."""

    states = ()

    def start(self, t0, inputs):
        raise NotImplementedError

    def step(self, t, h, inputs):
        raise NotImplementedError

    def save(self):
        raise NotImplementedError

    def restore(self, state):
        raise NotImplementedError
