"""Observer-based sliding-mode control laws, eqs. (12)-(31).

    sigma = S (x - x_r) + S_I xi,  xi = int (x3 - x_r3) dt         (12), integral surface
    u     = u_eq + u_n                                             (14)
    u_eq  = -(S B)^-1 [S A x + K sigma - S dx_r/dt + S_I (x3 - x_r3)] (16)
    u_n   = -e_hat                                                 (17)
with e_hat from one of three observers:
    signDO: u_n = -K1 sign(sigma)                        (21)
    UDE:    u_n = -(S B)^-1 / tau [sigma + K2 int sigma] (26)
    STA:    u_n = -K3 |sigma|^(1/2) sign(sigma) + v,  v' = -K4 sign(sigma)   (31, errata)

Integral sliding surface (integral sliding mode; V. Utkin, J. Shi, "Integral sliding mode in systems
operating under uncertainty conditions", Proc. 35th IEEE CDC, 1996): S_I (integral_gain, default 0) adds
the integral xi of the tracked output error e3 = x3 - x_r3 (heading psi on the steering plane, depth z on
the diving plane, the third state of both, as LQI's integral) to sigma. Then
    sigma' = S (A x + B u - dx_r/dt) + S_I e3,
and sigma' = -K sigma + S B (e + u_n) (eq. 18) gives u_eq of (16) with the term S_I e3 in the
bracket. On sigma = 0 the sliding motion S e + S_I xi = 0 has xi' = e3, so a constant error e3 cannot
persist: xi would grow without bound while S e stays bounded. With S_I = 0 the law is eqs. (12) and (16)
operation for operation (the integral terms are not even evaluated, so the numbers are bit for bit today's).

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
integrator runs as without a limit. The integral surface's xi is integrated conditionally in the
same way: its increment h e3 is skipped while the demand is beyond the limit and the increment pushes it
further out, through u_eq's -(S B)^-1 K S_I h e3 (the observers' terms in sigma act the same way in the
"sigma" and "input" readings: each opposes sigma). signDO has no integrator of its own: only xi winds up.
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

    def __init__(self, a, b, s, k, make_observer, u_limit=None, anti_windup=True, integral_gain=0.0):
        """make_observer(sb) builds the observer once S B is known to be invertible; u_limit: the clamp of u
        (None: none); anti_windup: with u_limit, integrate the observer and xi conditionally (module docstring);
        integral_gain: S_I of the integral surface [1/s] (0: the surface of eq. 12)."""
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
        self.integral_gain = integral_gain
        self.xi = 0.0  # int (x3 - x_r3) dt of the integral surface [unit of x3 times s]; 0 while S_I = 0
        self.error = 0.0  # x3 - x_r3 of the last sample [unit of x3]; 0 while S_I = 0
        self.sigma = self.u_eq = self.u_n = self.e_hat = self.u = 0.0
        self.demand = 0.0  # the raw demand u_eq + u_n of the last sample, before the clamp

    def update(self, x1, x2, x3, xr1, xr2, xr3, dxr1, dxr2, dxr3):
        s1, s2, s3 = self.s
        sa1, sa2, sa3 = self._sa
        s_i = self.integral_gain
        sigma = s1 * (x1 - xr1) + s2 * (x2 - xr2) + s3 * (x3 - xr3)
        if s_i:
            sigma += s_i * self.xi
        self.sigma = sigma
        bracket = sa1 * x1 + sa2 * x2 + sa3 * x3 + self.k * sigma - (s1 * dxr1 + s2 * dxr2 + s3 * dxr3)
        if s_i:
            error = self.error = x3 - xr3
            bracket += s_i * error
        self.u_eq = -self._inv_sb * bracket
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
        outward = self.outward()
        self.observer.advance(self.sigma, h, outward)
        if self.integral_gain:
            increment = h * self.error
            if not winds_up(outward, -self._inv_sb * self.k * self.integral_gain * increment):
                self.xi += increment

    def sample(self, inputs):
        self.update(*inputs)
        return self.u, self.u_eq, self.u_n, self.sigma, self.e_hat

    def save(self):
        return {"sigma": self.sigma, "demand": self.demand, "xi": self.xi, "error": self.error,
                "observer": self.observer.save()}

    def restore(self, state):
        self.sigma, self.demand, self.xi, self.error = state["sigma"], state["demand"], state["xi"], state["error"]
        self.observer.restore(state["observer"])
