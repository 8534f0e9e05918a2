"""ThirdOrderPlant FMU: the benchmark plant of eq. (32)."""
import math

from plant_fmu.fmi_base import CosimSlave, ModelError, finite
from plant_fmu.third_order import X0, third_order_plant


class ThirdOrderPlant(CosimSlave):
    """x1' = x2, x2' = x3, x3' = u + d (eq. 32), integrated exactly with u and d held."""

    description = "Third-order benchmark plant of eq. (32), exact zero-order-hold integration"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for i, x0 in enumerate(X0, start=1):
            self.real_parameter(f"x{i}_0", x0, "1", f"initial value of x{i}")
        self.real_input("u", 0.0, "1", "control input u, held over the step")
        self.real_input("d", 0.0, "1", "matched disturbance d, held over the step")
        for i in (1, 2, 3):
            self.real_output(f"x{i}", X0[i - 1], "1", f"state x{i} at the end of the step")
        self.real_output("e", 0.0, "1", "true lumped uncertainty e = d (no parametric uncertainty): the d held "
                                        "over the last step (at initialisation: the d set so far)")
        self.plant = None

    def initialize(self):
        x0 = [finite(f"x{i}_0", getattr(self, f"x{i}_0")) for i in (1, 2, 3)]
        self.plant = third_order_plant(x0)
        self.x1, self.x2, self.x3 = x0
        self.e = self.d

    def step(self, current_time, step_size):
        u, d = self.u, self.d
        if not (math.isfinite(u) and math.isfinite(d)):
            raise ModelError(f"input u = {u!r}, d = {d!r}: inputs must be finite")
        plant = self.plant
        plant.step(u, d, step_size)
        self.x1, self.x2, self.x3, self.e = plant.x1, plant.x2, plant.x3, d

    def save_state(self):
        p = self.plant
        return [p.x1, p.x2, p.x3]

    def restore_state(self, state):
        self.plant.x1, self.plant.x2, self.plant.x3 = state
