"""The AuvPlant's model: the NPS AUV II's linearised steering and diving planes, eqs. (2)-(5).

Their matrices (x = [v r psi] with the rudder, x = [q theta z] with the stern plane) come from
auv_cosim.vehicle.planes. depth_sign = +1 counts z positive up (the convention under which the paper's
S_z gives a stable sliding surface); -1 is NED depth, positive down.

The plant model adds the paper's parametric uncertainty (eqs. 40, 45) by
scaling the hydrodynamic coefficients, and the matched disturbance of each
plane through the nominal input vector: x' = A_p x + b_p delta + b d.
delta is the fin angle: the command as is (the paper), clamped, or the output of
a fin actuator (auv_cosim.plant_fmu.common.fin_actuator), none of which the paper models.
"""
import math
import random

from auv_cosim.vehicle import nps_auv2
from auv_cosim.vehicle.planes import diving_matrices, steering_matrices
from auv_cosim.plant_fmu.common.fin_actuator import FinActuator
from auv_cosim.plant_fmu.common.plant import Plant
from auv_cosim.plant_fmu.common.linear3 import LinearPlant3
from auv_cosim.plant_fmu.common.summation import left_to_right_sum
from auv_cosim.vehicle.paper_gains import SURFACE_Y, SURFACE_Z


def uncertainty_factors(p, seed=0):
    """Factor (1 + p_i) for every hydrodynamic coefficient.

    seed == 0: every coefficient scaled by exactly (1 + p). seed > 0: p_i = p * U(-1, 1)
    drawn per coefficient, in a fixed order, from Python's Mersenne Twister.
    """
    if seed == 0:
        return {name: 1.0 + p for name in nps_auv2.HYDRODYNAMIC_COEFFICIENTS}
    rng = random.Random(seed)
    return {name: 1.0 + p * rng.uniform(-1.0, 1.0) for name in nps_auv2.HYDRODYNAMIC_COEFFICIENTS}


def _scaled(coefficients, factors):
    return {name: value * factors[name] for name, value in coefficients.items()}


def _dot(s, x):
    return s[0] * x[0] + s[1] * x[1] + s[2] * x[2]


class LumpedUncertainty:
    """e = (S b)^-1 S (dA x + db delta) + d: what the observers estimate (eqs. 10, 42)."""

    def __init__(self, surface, a_nominal, b_nominal, a_plant, b_plant, label="S"):
        sb = _dot(surface, b_nominal)
        if not (sb != 0.0 and math.isfinite(sb) and math.isfinite(1.0 / sb)):
            raise ValueError(f"S*b = {sb!r} for the surface {label} = {tuple(surface)} and the input b = "
                             f"{tuple(b_nominal)}: must be non-zero with a finite inverse (the surface must see b)")
        self.inv_sb = 1.0 / sb
        self.s_da = tuple(
            left_to_right_sum(surface[i] * (a_plant[i][j] - a_nominal[i][j]) for i in range(3)) for j in range(3)
        )
        self.s_db = left_to_right_sum(surface[i] * (b_plant[i] - b_nominal[i]) for i in range(3))
        if not all(math.isfinite(v) for v in (*self.s_da, self.s_db)):
            raise ValueError(f"{label} (A_p - A, b_p - b) = {(*self.s_da, self.s_db)}: not finite, the surface "
                             f"{label} = {tuple(surface)} is too large")

    def value(self, x1, x2, x3, delta, d):
        s = self.s_da
        return self.inv_sb * (s[0] * x1 + s[1] * x2 + s[2] * x3 + self.s_db * delta) + d


class AuvPlane:
    """One plane: perturbed plant, nominal model, lumped e and the fin between command and plant.

    The fin is one of: the command as is (no fin_limit, no actuator: the paper's plant),
    the command clamped to +-fin_limit, or the fin actuator (auv_cosim.plant_fmu.common.fin_actuator:
    lag -> rate limit -> stops at +-fin_limit). ``delta`` is the fin input of the last
    step, its exact mean over the step, which drives the zero-order-hold map; ``fin`` is
    the fin angle at the end of the step (both the held angle without actuator).
    """

    def __init__(self, a_nominal, b_nominal, a_plant, b_plant, surface, x0, fin_limit=None, label="S",
                 actuator=None):
        self.nominal = (a_nominal, b_nominal)
        self.plant = LinearPlant3(a_plant, b_plant, b_nominal, x0)
        self.lumped = LumpedUncertainty(surface, a_nominal, b_nominal, a_plant, b_plant, label)
        self.fin_limit = fin_limit  # rad, or None: no stop without the actuator
        self.actuator = actuator  # FinActuator, or None
        self.command = 0.0  # rad, the fin command held over the last step
        self.delta = 0.0  # rad, mean fin angle over the last step (the plane's input)
        self.d = 0.0  # rad, matched disturbance held over the last step

    def applied(self, command):
        """The fin angle the plant sees without actuator: the command, clamped if a limit is set."""
        limit = self.fin_limit
        if limit is None:
            return command
        return limit if command > limit else -limit if command < -limit else command

    @property
    def fin(self):
        """The fin angle now [rad]: the actuator's, or the held angle without actuator."""
        return self.delta if self.actuator is None else self.actuator.angle

    @property
    def saturated(self):
        """1.0 while the deflection limit binds, else 0.0 (always 0.0 without a limit).

        It binds when the held command is at or beyond +-limit: the clamp acts, or the actuator drives the
        fin into its stop (resting on it, or still on its way). Not "the angle equals the limit": under a
        command exactly at the limit, as a controller clamped to the fin limit gives, the lag only
        approaches the stop.
        """
        limit = self.fin_limit if self.actuator is None else self.actuator.limit
        return 1.0 if limit is not None and abs(self.command) >= limit else 0.0

    def start(self, command, d):
        """The fin and current at the start time: the actuator's initial angle, else the command as applied."""
        self.command = command
        self.delta = self.applied(command) if self.actuator is None else self.actuator.angle
        self.d = d

    def step(self, command, d, h):
        self.command = command
        self.delta = self.applied(command) if self.actuator is None else self.actuator.step(command, h)
        self.d = d
        self.plant.step(self.delta, d, h)

    @property
    def e(self):
        """The true lumped uncertainty now, with the state and the fin angle of this instant."""
        p = self.plant
        return self.lumped.value(p.x1, p.x2, p.x3, self.fin, self.d)

    def save(self):
        p = self.plant
        return [p.x1, p.x2, p.x3, self.delta, self.d] + ([] if self.actuator is None else [self.actuator.save()])

    def restore(self, state):
        p = self.plant
        p.x1, p.x2, p.x3, self.delta, self.d = state[:5]
        if self.actuator is not None:
            self.actuator.restore(state[5])


def auv_planes(u0=nps_auv2.DESIGN_SPEED, rho=nps_auv2.RHO, depth_sign=1, uncertainty=0.0,
               seed=0, surface_y=None, surface_z=None, x0_y=(0.0, 0.0, 0.0),
               x0_z=(0.0, 0.0, 0.0), fin_limit=None, fin_dynamics=None):
    """(steering, diving) AuvPlane pair: nominal model at (u0, rho), plant perturbed by p.

    fin_limit [rad]: the fins' deflection limit (None: none). fin_dynamics: None (the fin is
    the command, clamped to fin_limit if one is set), or (rate_limit [rad/s], time_constant [s])
    of a fin actuator per plane (auv_cosim.plant_fmu.common.fin_actuator), which needs fin_limit; its fins
    start centred (0 rad).
    """
    for name, value in (("u0", u0), ("rho", rho)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} = {value!r} must be a positive finite number")
    if depth_sign not in (1, -1):
        raise ValueError(f"depth_sign = {depth_sign!r} must be +1 (z up) or -1 (z down, NED)")
    if not (math.isfinite(uncertainty) and -1.0 < uncertainty < 1.0):
        raise ValueError(f"uncertainty = {uncertainty!r} must lie in (-1, 1)")
    if fin_limit is not None and not (math.isfinite(fin_limit) and fin_limit > 0.0):
        raise ValueError(f"fin_limit = {fin_limit!r} must be a positive finite angle")
    if fin_dynamics is not None and fin_limit is None:
        raise ValueError(f"fin_dynamics = {fin_dynamics!r} needs a fin_limit: the actuator has stops")
    factors = uncertainty_factors(uncertainty, seed)
    try:
        a_y, b_y = steering_matrices(u0, rho)
        a_z, b_z = diving_matrices(u0, rho, depth_sign)
        ap_y, bp_y = steering_matrices(u0, rho, _scaled(nps_auv2.STEERING, factors))
        ap_z, bp_z = diving_matrices(u0, rho, depth_sign, _scaled(nps_auv2.DIVING, factors))
        finite = all(math.isfinite(v) for matrix in (a_y, a_z, ap_y, ap_z) for row in matrix for v in row) \
            and all(math.isfinite(v) for b in (b_y, b_z, bp_y, bp_z) for v in b)
    except OverflowError:
        finite = False
    if not finite:
        raise ValueError(f"u0 = {u0!r}, rho = {rho!r}: the plane matrices overflow floating point")
    def fin():
        return None if fin_dynamics is None else FinActuator(fin_limit, *fin_dynamics)

    steering = AuvPlane(a_y, b_y, ap_y, bp_y, surface_y or SURFACE_Y, x0_y, fin_limit, "S_y", fin())
    diving = AuvPlane(a_z, b_z, ap_z, bp_z, surface_z or SURFACE_Z, x0_z, fin_limit, "S_z", fin())
    return steering, diving


class AuvPlanesModel(Plant):
    """Both planes as one component model: inputs (delta_r, delta_s, d_y, d_z), outputs
    (v, r, psi, q, theta, z, e_y, e_z, delta_r_applied, delta_s_applied, delta_r_saturated,
    delta_s_saturated).

    Each plane is integrated by its zero-order-hold map driven by the fin input of the step
    (AuvPlane): exactly when the fin is the command (as is or clamped), to second order in h
    with the fin actuator (the fin angle itself exact, auv_cosim.plant_fmu.common.fin_actuator).
    delta_*_applied is the mean fin angle over the last step; delta_*_saturated is 1.0 while
    the deflection limit binds (AuvPlane.saturated). e_y, e_z are the true lumped
    uncertainties of the state, fin angle and current at the end of the step: what the plant
    adds to the nominal model given the fin it actually has, so S x' = S A x + S b (fin + e);
    with the actuator on, the controller's observer sees in addition the actuator's error
    (fin - command), which e leaves out.
    """

    states = ("v", "r", "psi", "q", "theta", "z")

    def __init__(self, steering, diving):
        self.steering, self.diving = steering, diving

    def _outputs(self):
        steering, diving = self.steering, self.diving
        sp, dp = steering.plant, diving.plant
        return (sp.x1, sp.x2, sp.x3, dp.x1, dp.x2, dp.x3, steering.e, diving.e, steering.delta, diving.delta,
                steering.saturated, diving.saturated)

    def start(self, t0, inputs):
        delta_r, delta_s, d_y, d_z = inputs
        self.steering.start(delta_r, d_y)
        self.diving.start(delta_s, d_z)
        return self._outputs()

    def step(self, t, h, inputs):
        delta_r, delta_s, d_y, d_z = inputs
        self.steering.step(delta_r, d_y, h)
        self.diving.step(delta_s, d_z, h)
        return self._outputs()

    def save(self):
        return [self.steering.save(), self.diving.save()]

    def restore(self, state):
        steering, diving = state
        self.steering.restore(steering)
        self.diving.restore(diving)
