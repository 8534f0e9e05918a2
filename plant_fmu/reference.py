"""Reference trajectories x_r and dx_r/dt of the steering and diving planes.

The paper shows a step change in depth and a sinusoidal heading but gives no
numbers; the shapes and their parameters are ours (see the Reference FMU).
A scalar signal y(t) provides y and its first three derivatives:
  constant: y = offset
  steps:    y = offset + amplitude * square wave, switching at start_time and,
            if period > 0, every period after it; each switch passes through
            1/(tau s + 1)^3 in closed form, so y is three times differentiable
  sine:     y = offset + amplitude * sin(omega t + phase)
The plane references are kinematically consistent:
  steering x_r = [0, psi', psi],        dx_r = [0, psi'', psi']
  diving   x_r = [z''/c, z'/c, z],      dx_r = [z'''/c, z''/c, z'],  c = depth_sign * u0
(theta = z'/c follows from z' = c theta, eq. 4; q = theta').
"""
import math

SIGNAL_MODES = frozenset({"constant", "steps", "sine"})
_SETTLED = 60.0  # switches older than 60 tau have reached their level to rounding


class Signal:
    """y(t) and its first three derivatives for one of SIGNAL_MODES."""

    def __init__(self, mode, offset=0.0, amplitude=0.0, start_time=0.0, period=0.0, tau=1.0,
                 omega=0.0, phase=0.0):
        if mode not in SIGNAL_MODES:
            raise ValueError(f"mode {mode!r} is not one of {', '.join(sorted(SIGNAL_MODES))}")
        if mode == "steps" and not tau > 0.0:
            raise ValueError(f"filter time constant tau = {tau!r} must be positive")
        if mode == "steps" and not period >= 0.0:
            raise ValueError(f"step period = {period!r} must not be negative")
        self.mode, self.offset, self.amplitude = mode, offset, amplitude
        self.start_time, self.period, self.tau, self.omega, self.phase = start_time, period, tau, omega, phase

    def derivatives(self, t):
        """(y, y', y'', y''') at time t."""
        if self.mode == "constant":
            return self.offset, 0.0, 0.0, 0.0
        if self.mode == "sine":
            a, w = self.amplitude, self.omega
            s, c = math.sin(w * t + self.phase), math.cos(w * t + self.phase)
            return self.offset + a * s, a * w * c, -a * w * w * s, -a * w * w * w * c
        return self._steps(t)

    def _steps(self, t):
        if t < self.start_time:
            return self.offset, 0.0, 0.0, 0.0
        if self.period > 0.0:
            count = math.floor((t - self.start_time) / self.period) + 1
            oldest = max(0, count - 1 - math.ceil(_SETTLED * self.tau / self.period))
        else:
            count, oldest = 1, 0
        a = 1.0 / self.tau
        y = count % 2  # sum of the switch signs +1, -1, +1, ... once settled
        dy = ddy = dddy = 0.0
        for k in range(oldest, count):
            sign = 1.0 if k % 2 == 0 else -1.0
            s = t - (self.start_time + k * self.period)
            decay = math.exp(-a * s)
            y -= sign * decay * (1.0 + a * s + 0.5 * (a * s) ** 2)
            dy += sign * a * decay * 0.5 * (a * s) ** 2
            ddy += sign * a ** 3 * decay * (s - 0.5 * a * s * s)
            dddy += sign * a ** 3 * decay * (1.0 - 2.0 * a * s + 0.5 * (a * s) ** 2)
        amp = self.amplitude
        return self.offset + amp * y, amp * dy, amp * ddy, amp * dddy


def steering_reference(heading, t):
    """(x_r, dx_r) of the steering plane [v r psi] from the heading signal."""
    psi, dpsi, ddpsi, _ = heading.derivatives(t)
    return (0.0, dpsi, psi), (0.0, ddpsi, dpsi)


def diving_reference(depth, t, u0, depth_sign):
    """(x_r, dx_r) of the diving plane [q theta z] from the depth signal."""
    z, dz, ddz, dddz = depth.derivatives(t)
    c = depth_sign * u0
    return (ddz / c, dz / c, z), (dddz / c, ddz / c, dz)
