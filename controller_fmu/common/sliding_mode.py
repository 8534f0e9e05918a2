"""Observer-based sliding-mode control laws, eqs. (12)-(31).

    sigma = S (x - x_r)                                  (12)
    u     = u_eq + u_n                                   (14)
    u_eq  = -(S B)^-1 [S A x + K sigma - S dx_r/dt]      (16)
    u_n   = -e_hat                                       (17)
with e_hat from one of three observers:
    signDO: u_n = -K1 sign(sigma)                        (21)
    UDE:    u_n = -(S B)^-1 / tau [sigma + K2 int sigma] (26)
    STA:    u_n = -K3 |sigma|^(1/2) sign(sigma) + v,  v' = -K4 sign(sigma)   (31, errata)

Gain domain (README, "Readings of the paper"). Eqs. (20)-(31) are written for x' = u + d,
but sigma' = -K sigma + S B (e + u_n) (eq. 18). For signDO and STA the observer
term w(sigma) of (21)/(31) enters u_n in one of three readings:
    "sigma":   u_n = (S B)^-1 w    gains act on sigma', like eq. (26)
    "input":   u_n = sign(S B) w   gains in input units, turned to oppose sigma
    "printed": u_n = w             literally as printed; destabilising when S B < 0
Sampling: the controller is sampled once per step h (zero-order hold), its
integrators (int sigma, v) advance by explicit Euler on the previous sample; the STA
can instead take the implicit step of Brogliato, Polyakov & Efimov (2020) (Sta, below).

Output limit and anti-windup: with u_limit set, u is clamped to +-u_limit. The
observers' integrators then use conditional integration (Astrom & Hagglund, Advanced
PID Control, ISA 2006, the section on integrator windup): an increment of the UDE's
int sigma or of the STA's v is skipped while the raw demand u_eq + u_n of the sample is
beyond the limit and the increment would push the demand further out; otherwise the
integrator runs as without a limit. signDO has no integrator, so nothing winds up.
"""
import math

from auv_cosim.controller_fmu.common.controller import Controller
from auv_cosim.plant_fmu.common.summation import left_to_right_sum

GAIN_DOMAINS = frozenset({"sigma", "input", "printed"})
DISCRETISATIONS = frozenset({"explicit", "implicit"})


def sign(value):
    return 1.0 if value > 0.0 else -1.0 if value < 0.0 else 0.0


def winds_up(outward, change):
    """True if a change of the demand pushes it further beyond the limit it is already beyond.

    outward: +1 (demand above +u_limit), -1 (below -u_limit) or 0 (within, or no limit);
    change: the change of u_n the integrator increment would cause.
    """
    return outward * change > 0.0


def domain_factor(domain, sb):
    """Factor applied to the observer term w(sigma) in the given gain domain."""
    if domain == "sigma":
        return 1.0 / sb
    if domain == "input":
        return sign(sb)
    if domain == "printed":
        return 1.0
    raise ValueError(f"gain_domain {domain!r} is not one of {', '.join(sorted(GAIN_DOMAINS))}")


class SlidingModeController(Controller):
    """u = u_eq + u_n for one plane (eqs. 14, 16, 17), with an optional output limit.

    ``update`` samples the inputs and sets sigma, u_eq, u_n, e_hat and u;
    ``advance(h)`` moves the observer's integrators over the step that follows.
    S A and (S B)^-1 are computed once, so a sample costs a few float operations.
    As a controller (auv_cosim.controller_fmu.common.controller) its outputs are
    (u, u_eq, u_n, sigma, e_hat).
    """

    def __init__(self, a, b, s, k, make_observer, u_limit=None, anti_windup=True):
        """make_observer(sb) builds the observer once S B is known to be invertible; u_limit: the clamp of u
        (None: none); anti_windup: with u_limit, integrate the observer conditionally (module docstring)."""
        self.a, self.b, self.s, self.k = a, b, s, k
        self.sb = s[0] * b[0] + s[1] * b[1] + s[2] * b[2]
        if not (self.sb != 0.0 and math.isfinite(self.sb) and math.isfinite(1.0 / self.sb)):
            raise ValueError(f"S*B = {self.sb!r} (S = {s}, B = {b}) must be non-zero with a finite inverse: "
                             "else the sliding surface does not see the input, (S B)^-1 in eq. (16) is singular")
        self._inv_sb = 1.0 / self.sb
        self._sa = tuple(left_to_right_sum(s[i] * a[i][j] for i in range(3)) for j in range(3))
        if not all(math.isfinite(v) for v in self._sa):
            raise ValueError(f"S A = {self._sa} (S = {s}, A = {a}) is not finite: A or S too large")
        self.observer = make_observer(self.sb)
        self.u_limit = u_limit
        self.anti_windup = anti_windup
        self.sigma = self.u_eq = self.u_n = self.e_hat = self.u = 0.0
        self.demand = 0.0  # the raw demand u_eq + u_n of the last sample, before the clamp

    def update(self, x1, x2, x3, xr1, xr2, xr3, dxr1, dxr2, dxr3):
        s1, s2, s3 = self.s
        sa1, sa2, sa3 = self._sa
        sigma = s1 * (x1 - xr1) + s2 * (x2 - xr2) + s3 * (x3 - xr3)
        self.sigma = sigma
        self.u_eq = -self._inv_sb * (sa1 * x1 + sa2 * x2 + sa3 * x3 + self.k * sigma
                                     - (s1 * dxr1 + s2 * dxr2 + s3 * dxr3))
        u_n = self.observer.u_n(sigma)
        self.u_n = u_n
        self.e_hat = -u_n
        u = self.demand = self.u_eq + u_n
        limit = self.u_limit
        if limit is not None:
            u = limit if u > limit else -limit if u < -limit else u
        self.u = u

    def outward(self):
        """+1 or -1 while the last raw demand is beyond +u_limit or -u_limit and anti-windup is on, else 0."""
        limit, demand = self.u_limit, self.demand
        if limit is None or not self.anti_windup:
            return 0.0
        return 1.0 if demand > limit else -1.0 if demand < -limit else 0.0

    def advance(self, h):
        self.observer.advance(self.sigma, h, self.outward())

    def sample(self, inputs):
        self.update(*inputs)
        return self.u, self.u_eq, self.u_n, self.sigma, self.e_hat

    def save(self):
        return {"sigma": self.sigma, "demand": self.demand, "observer": self.observer.save()}

    def restore(self, state):
        self.sigma, self.demand = state["sigma"], state["demand"]
        self.observer.restore(state["observer"])
