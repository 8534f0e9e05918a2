"""ThirdOrderPlant FMU: the benchmark plant of eq. (32)."""
from auv_cosim.fmi.description import Experiment, FmuDescription, real_input, real_output, real_parameter
from auv_cosim.fmi.slave import ModelSlave
from auv_cosim.plant_fmu.third_order_plant.model import X0, ThirdOrderModel

# the paper's benchmark runs (section 3.2.4, figs. 4-9): 40 s at h = 1e-4 s, the step its claims need
BENCHMARK_EXPERIMENT = Experiment(start=0.0, stop=40.0, step=1e-4)


def model(p):
    return ThirdOrderModel((p["x1_0"], p["x2_0"], p["x3_0"]))


FMU = FmuDescription(
    "ThirdOrderPlant", "Third-order benchmark plant of eq. (32), exact zero-order-hold integration", "plant",
    tuple(real_parameter(f"x{i}_0", x0, "1", f"initial value of x{i}") for i, x0 in enumerate(X0, start=1))
    + (real_input("u", 0.0, "1", "control input u, held over the step"),
       real_input("d", 0.0, "1", "matched disturbance d, held over the step"))
    + tuple(real_output(f"x{i}", X0[i - 1], "1", f"state x{i} at the end of the step") for i in (1, 2, 3))
    + (real_output("e", 0.0, "1", "true lumped uncertainty e = d (no parametric uncertainty): the d held over the "
                                  "last step (at initialisation: the d set so far)"),),
    model, experiment=BENCHMARK_EXPERIMENT)


class ThirdOrderPlant(ModelSlave):
    """x1' = x2, x2' = x3, x3' = u + d (eq. 32), integrated exactly with u and d held."""

    fmu = FMU
