"""The paper's third-order benchmark plant, eq. (32).

    x1' = x2,  x2' = x3,  x3' = u + d,  y = x1
"""
from auv_cosim.plant_fmu.common.plant import Plant
from auv_cosim.plant_fmu.common.linear3 import LinearPlant3

A = ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
B = (0.0, 0.0, 1.0)
X0 = (1.0, 1.0, 1.0)  # initial state of section 3.2.4


def third_order_plant(x0=X0):
    """Eq. (32) with matched disturbance d entering like u."""
    return LinearPlant3(A, B, B, x0)


class ThirdOrderModel(Plant):
    """The plant of eq. (32) as a component model: inputs (u, d), outputs (x1, x2, x3, e).

    Integrated exactly (zero-order-hold map of the linear plant). e = d: the benchmark
    has no parametric uncertainty, so the lumped uncertainty is the d held over the
    last step (at the start: the d set so far).
    """

    states = ("x1", "x2", "x3")

    def __init__(self, x0=X0):
        self.plant = third_order_plant(x0)

    def _outputs(self, d):
        p = self.plant
        return p.x1, p.x2, p.x3, d

    def start(self, t0, inputs):
        return self._outputs(inputs[1])

    def step(self, t, h, inputs):
        u, d = inputs
        self.plant.step(u, d, h)
        return self._outputs(d)

    def save(self):
        p = self.plant
        return [p.x1, p.x2, p.x3]

    def restore(self, state):
        self.plant.x1, self.plant.x2, self.plant.x3 = state
