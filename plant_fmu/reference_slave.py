"""Reference FMU: x_r and dx_r/dt of the steering and diving planes."""
from plant_fmu import nps_auv2
from plant_fmu.fmi_base import CosimSlave, ModelError, choice, finite, positive
from plant_fmu.auv import steering_matrices
from plant_fmu.reference import SIGNAL_MODES, Signal, SwayDynamics, diving_reference, steering_reference

SIGNAL_PARAMETERS = (  # name, unit suffix of the signal, description
    ("offset", "", "offset"),
    ("amplitude", "", "amplitude (of the steps or of the sine)"),
    ("start_time", "s", "'steps': time of the first switch"),
    ("period", "s", "'steps': time between switches (0: one step only)"),
    ("tau", "s", "'steps': time constant of the 1/(tau s + 1)^3 smoothing"),
    ("omega", "rad/s", "'sine': angular frequency"),
    ("phase", "rad", "'sine': phase"),
)
DEFAULTS = {
    "heading": {"mode": "sine", "offset": 0.0, "amplitude": 0.5, "start_time": 0.0, "period": 0.0,
                "tau": 1.0, "omega": 0.1, "phase": 0.0},
    "depth": {"mode": "steps", "offset": 0.0, "amplitude": -2.0, "start_time": 10.0, "period": 40.0,
              "tau": 1.5, "omega": 0.0, "phase": 0.0},
}
OUTPUTS = {
    "v_r": ("m/s", "reference sway velocity: the nominal sway response to the heading"), "r_r": ("rad/s", "reference yaw rate psi_r'"),
    "psi_r": ("rad", "reference heading"),
    "dv_r": ("m/s2", "d/dt v_r"), "dr_r": ("rad/s2", "d/dt r_r"), "dpsi_r": ("rad/s", "d/dt psi_r"),
    "q_r": ("rad/s", "reference pitch rate theta_r'"), "theta_r": ("rad", "reference pitch z_r'/(depth_sign u0)"),
    "z_r": ("m", "reference vertical position (same sign convention as the plant's z)"),
    "dq_r": ("rad/s2", "d/dt q_r"), "dtheta_r": ("rad/s", "d/dt theta_r"), "dz_r": ("m/s", "d/dt z_r"),
}


class Reference(CosimSlave):
    """Heading and depth references, kinematically consistent with the linearised planes."""

    description = ("Reference trajectories of the AUV planes: x_r = [v r psi]_r, [q theta z]_r and their "
                   "time derivatives, from a heading and a depth signal (constant, smoothed steps or sine)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.real_parameter("u0", nps_auv2.DESIGN_SPEED, "m/s", "surge speed u0 (as in the plant)")
        self.real_parameter("rho", nps_auv2.RHO, "kg/m3", "water density (as in the plant): nominal sway dynamics")
        self.integer_parameter("depth_sign", 1, "+1 z positive up, -1 NED depth (as in the plant)")
        for signal, unit in (("heading", "rad"), ("depth", "m")):
            defaults = DEFAULTS[signal]
            self.string_parameter(f"{signal}_mode", defaults["mode"],
                                  f"{signal} signal: one of {', '.join(sorted(SIGNAL_MODES))}")
            for key, own_unit, text in SIGNAL_PARAMETERS:
                self.real_parameter(f"{signal}_{key}", defaults[key], own_unit or unit, f"{signal} {text}")
        for name, (unit, text) in OUTPUTS.items():
            self.real_output(name, 0.0, unit, text)
        self.heading = self.depth = self.sway = None

    def initialize(self):
        self.speed = positive("u0", self.u0)
        try:
            self.sway = SwayDynamics(*steering_matrices(self.speed, positive("rho", self.rho)))
        except ValueError as error:
            raise ModelError(f"u0 = {self.u0!r}, rho = {self.rho!r}: {error}") from None
        if self.depth_sign not in (1, -1):
            raise ModelError(f"depth_sign = {self.depth_sign!r} must be +1 or -1")
        signals = []
        for signal in ("heading", "depth"):
            mode = choice(f"{signal}_mode", getattr(self, f"{signal}_mode"), SIGNAL_MODES)
            values = {key: finite(f"{signal}_{key}", getattr(self, f"{signal}_{key}"))
                      for key, _, _ in SIGNAL_PARAMETERS}
            try:
                signals.append(Signal(mode, **values))
            except ValueError as error:
                raise ModelError(f"{signal}: {error}") from None
        self.heading, self.depth = signals
        self._outputs(self.start_time)

    def _outputs(self, t):
        (self.v_r, self.r_r, self.psi_r), (self.dv_r, self.dr_r, self.dpsi_r) = steering_reference(self.heading, self.sway, t)
        (self.q_r, self.theta_r, self.z_r), (self.dq_r, self.dtheta_r, self.dz_r) = diving_reference(
            self.depth, t, self.speed, self.depth_sign)

    def step(self, current_time, step_size):
        self._outputs(current_time + step_size)

    def save_state(self):
        return []

    def restore_state(self, state):
        pass
