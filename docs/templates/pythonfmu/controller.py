"""A controller template for `auv-cosim check`: copy it, change `law`, build with
    pip install pythonfmu && pythonfmu build -f controller.py -d build --no-external-tool
and check the FMU it writes (the two waivers: what a pythonfmu FMU cannot pass, docs/your-own-fmu.md):
    auv-cosim check build/Controller.fmu --plane steering --junit check.xml --out check \
        --waive validate_fmu --waive calling_sequence

The law here is the sliding-mode equivalent control of eq. (16) of the paper, with an integral of sigma:
    sigma = S (x - x_r)
    u     = -(S B)^-1 [S A x + K sigma + Ki int sigma - S dx_r/dt], clamped to +-u_limit
Its parameters carry the names the systems bind on a controller (docs/your-own-fmu.md): A11..A33 and B1..B3 (the
plane's nominal model), S1..S3 (the sliding surface), K and u_limit; each system's values arrive at
initialisation. Ki is this template's own (a system binds none: its start value applies, --set Ki=... changes it).
Inputs x1..x3, x_r1..x_r3, dx_r1..dx_r3 and the output u follow the contract of docs/your-own-fmu.md; u is held
by the plant over the next step.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

MODEL = [f"A{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)] + ["B1", "B2", "B3", "S1", "S2", "S3"]
INPUTS = ["x1", "x2", "x3", "x_r1", "x_r2", "x_r3", "dx_r1", "dx_r2", "dx_r3"]


class Controller(Fmi2Slave):
    """One plane's controller: inputs the plane's states and reference, output the fin command u [rad]."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in MODEL:
            setattr(self, name, 0.0)
        self.S1, self.S2, self.S3, self.B3 = 0.0, 0.0, 1.0, 1.0
        self.K = 0.5  # 1/s: the rate sigma decays at
        self.Ki = 0.5  # 1/s2: the integral's gain
        self.u_limit = 0.349  # rad: the fins' limit
        for name in MODEL + ["K", "Ki", "u_limit"]:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.u = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.output))
        self.integral = 0.0  # int sigma dt since the start

    def law(self):
        """u from the inputs and the integral (the only state)."""
        a = [[getattr(self, f"A{i}{j}") for j in (1, 2, 3)] for i in (1, 2, 3)]
        b, s = (self.B1, self.B2, self.B3), (self.S1, self.S2, self.S3)
        x, x_r, dx_r = (self.x1, self.x2, self.x3), (self.x_r1, self.x_r2, self.x_r3), (self.dx_r1, self.dx_r2, self.dx_r3)
        sigma = sum(s[i] * (x[i] - x_r[i]) for i in range(3))
        s_a_x = sum(s[i] * sum(a[i][j] * x[j] for j in range(3)) for i in range(3))
        s_b = sum(s[i] * b[i] for i in range(3))
        demand = -(s_a_x + self.K * sigma + self.Ki * self.integral - sum(s[i] * dx_r[i] for i in range(3))) / s_b
        return sigma, max(-self.u_limit, min(self.u_limit, demand))

    def exit_initialization_mode(self):
        self.u = self.law()[1]

    def do_step(self, current_time, step_size):
        sigma, self.u = self.law()
        self.integral += step_size * sigma
        return True
