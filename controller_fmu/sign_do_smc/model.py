"""The sign(sigma) disturbance observer of the signDO-SMC, eq. (21); the sliding-mode law around it and the
gain domains are in auv_cosim.controller_fmu.common.sliding_mode."""
from auv_cosim.controller_fmu.common.sliding_mode import domain_factor, sign


class SignDo:
    """sign(sigma) disturbance observer, eq. (21): w = -K1 sign(sigma).

    No integrator: with an output limit nothing winds up, the clamp alone suffices.
    """

    def __init__(self, k1, domain, sb):
        self.k1 = k1
        self.factor = domain_factor(domain, sb)

    def u_n(self, sigma):
        return -self.factor * self.k1 * sign(sigma)

    def advance(self, sigma, h, outward=0.0):
        pass

    def save(self):
        return []

    def restore(self, state):
        pass
