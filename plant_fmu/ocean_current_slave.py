"""OceanCurrent FMU: matched current disturbances of eqs. (49)-(51) for both planes."""
from plant_fmu.current import PROFILE_NAMES, current_profile
from plant_fmu.fmi_base import CosimSlave, ModelError, choice, finite


class OceanCurrent(CosimSlave):
    """d_y(t), d_z(t): a paper profile, a general sinusoid, a Gauss-Markov current, or none."""

    description = ("Ocean-current disturbance generator in the paper's lumped, matched form (eqs. 49-51): "
                   "one output per plane, in input units")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        names = ", ".join(sorted(PROFILE_NAMES))
        for plane, text in (("y", "steering"), ("z", "diving")):
            self.string_parameter(f"profile_{plane}", "slow", f"{text} profile: one of {names} "
                                  "(slow: eq. 49, fast1: eq. 50, fast2: eq. 51, benchmark_fast: 5 sin(1.2 t))")
            self.real_parameter(f"bias_{plane}", 0.0, "rad", f"{text} 'sine' profile: bias")
            self.real_parameter(f"amplitude_{plane}", 1.0, "rad", f"{text} 'sine' profile: amplitude")
            self.real_parameter(f"omega_{plane}", 0.2, "rad/s", f"{text} 'sine' profile: angular frequency")
            self.real_parameter(f"phase_{plane}", 0.0, "rad", f"{text} 'sine' profile: phase")
        self.real_parameter("gm_mean", 0.0, "rad", "'gauss_markov' profile: mean current")
        self.real_parameter("gm_std", 0.1, "rad", "'gauss_markov' profile: stationary standard deviation")
        self.real_parameter("gm_time_constant", 20.0, "s", "'gauss_markov' profile: correlation time")
        self.real_parameter("gm_limit", 0.5, "rad", "'gauss_markov' profile: saturation of the random part")
        self.real_parameter("gm_sample_time", 0.1, "s", "'gauss_markov' profile: sample period of the process")
        self.integer_parameter("seed", 1, "'gauss_markov' profile: random seed (the diving plane uses seed + 1)")
        self.real_output("d_y", 0.0, "rad", "steering-plane disturbance d_y at the end of the step")
        self.real_output("d_z", 0.0, "rad", "diving-plane disturbance d_z at the end of the step")
        self.generators = None

    def initialize(self):
        if self.seed < 0:
            raise ModelError(f"seed = {self.seed} must not be negative")
        generators = []
        for offset, plane in enumerate(("y", "z")):
            name = choice(f"profile_{plane}", getattr(self, f"profile_{plane}"), PROFILE_NAMES)
            values = {key: finite(f"{key}_{plane}", getattr(self, f"{key}_{plane}"))
                      for key in ("bias", "amplitude", "omega", "phase")}
            gm = {key: finite(key, getattr(self, key))
                  for key in ("gm_mean", "gm_std", "gm_time_constant", "gm_limit", "gm_sample_time")}
            try:
                generators.append(current_profile(name, seed=self.seed + offset, **values, **gm))
            except ValueError as error:
                raise ModelError(str(error)) from None
        self.generators = generators
        self.d_y, self.d_z = (g.value(self.start_time) for g in generators)

    def step(self, current_time, step_size):
        t = current_time + step_size
        generator_y, generator_z = self.generators
        self.d_y = generator_y.value(t)
        self.d_z = generator_z.value(t)

    def save_state(self):
        return [g.save() for g in self.generators]

    def restore_state(self, state):
        for generator, saved in zip(self.generators, state):
            generator.restore(saved)
