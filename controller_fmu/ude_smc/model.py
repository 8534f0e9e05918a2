"""The uncertainty and disturbance estimator of the UDE-SMC, eqs. (24)-(26); the sliding-mode law around it and
the conditional integration are in auv_cosim.controller_fmu.common.sliding_mode."""
import math

from auv_cosim.controller_fmu.common.sliding_mode import winds_up


class Ude:
    """Uncertainty and disturbance estimator, eq. (26), int sigma by explicit Euler with conditional integration."""

    def __init__(self, tau, k2, sb):
        self.gain = 1.0 / (sb * tau)
        if not math.isfinite(self.gain):
            raise ValueError(f"1/(S B tau) = {self.gain!r} with S*B = {sb!r}, tau = {tau!r} is not finite: "
                             "tau too small")
        self.k2 = k2
        self.integral = 0.0

    def u_n(self, sigma):
        return -self.gain * (sigma + self.k2 * self.integral)

    def advance(self, sigma, h, outward=0.0):
        """int sigma += h sigma, skipped if that pushes the demand further beyond the limit (outward)."""
        increment = h * sigma
        if not winds_up(outward, -self.gain * self.k2 * increment):
            self.integral += increment

    def save(self):
        return [self.integral]

    def restore(self, state):
        (self.integral,) = state
