"""The super-twisting disturbance observer of the STA-SMC, eq. (31), explicit or implicit (Brogliato, Polyakov &
Efimov 2020); the sliding-mode law around it is in auv_cosim.controller_fmu.common.sliding_mode."""
import math

from auv_cosim.controller_fmu.common.sliding_mode import DISCRETISATIONS, domain_factor, sign, winds_up


def implicit_sta_step(sigma, v, h, k1, k2):
    """One implicit super-twisting controller step: (w_k, g_k) from sigma_k, v_k and the step h > 0.

    Brogliato, Polyakov & Efimov, "The implicit discretization of the super-twisting sliding-mode
    control algorithm", IEEE TAC 65(8), 2020, in the closed form of the design note
    sta-discretisation.md, section 2.1, with alpha = 1: with b = sigma_k + h v_k,
    - |b| <= h^2 k2 (discrete sliding, s~ = 0): g = b / (h^2 k2), w = v_k - b/h = -sigma_k / h;
    - otherwise s = sign(b), r = sqrt|s~| = (-h k1 + sqrt((h k1)^2 + 4 (|b| - h^2 k2))) / 2,
      written 2 (|b| - h^2 k2) / (h k1 + sqrt(...)) to avoid cancellation, g = s,
      w = -k1 r s + v_k - h k2 s.
    g in [-1, 1] is the selection of Sgn(s~): v_{k+1} = v_k - h k2 g, and w_k = -k1 r s + v_{k+1}.
    """
    b = sigma + h * v
    cell = h * h * k2
    if abs(b) <= cell:
        return v - b / h, (b / cell if cell > 0.0 else 0.0)
    s = sign(b)
    excess = abs(b) - cell
    r = 2.0 * excess / (h * k1 + math.sqrt((h * k1) ** 2 + 4.0 * excess))
    return -k1 * r * s + v - h * k2 * s, s


class Sta:
    """Super-twisting disturbance observer, eq. (31) with v' = -K4 sign(sigma): w = -K3 |sigma|^(1/2) sign(sigma) + v.

    discretisation "explicit" (the paper's reading): w_k from sigma_k and v_k, then
    v_{k+1} = v_k - h K4 sign(sigma_k) (explicit Euler). "implicit": w_k and the selection
    g_k of Sgn from implicit_sta_step (K3 = k1, K4 = k2), then v_{k+1} = v_k - h K4 g_k;
    sigma domain only (u_n = w / (S B): the step solves sigma' = -K sigma + S B e + w).
    Which h: the controller contract samples after each step (advance(h), then sample),
    so at sample k the implicit step uses the h of the step just made, i.e. the
    communication step the FMU is called with (the same at every step of a fixed-step
    master); v then advances over the step actually made after the sample, with the
    selection g_k held. Before the first step no h is known: the first sample uses the
    limit h -> 0 of the implicit step, which is the explicit w_0 with g_0 = sign(sigma_0).
    With fixed h this is exactly the scheme of the design note, section 2.1.
    With an output limit v is integrated conditionally (module docstring), in both schemes.
    State: v, g and the last h.
    """

    def __init__(self, k3, k4, domain, sb, discretisation="explicit"):
        if discretisation not in DISCRETISATIONS:
            raise ValueError(f"discretisation {discretisation!r} is not one of {', '.join(sorted(DISCRETISATIONS))}")
        if discretisation == "implicit" and domain != "sigma":
            raise ValueError(f"discretisation = 'implicit' needs gain_domain = 'sigma', not {domain!r}: the implicit "
                             "step solves sigma' = -K sigma + S B e + w, the sigma reading u_n = w / (S B)")
        self.k3, self.k4 = k3, k4
        self.factor = domain_factor(domain, sb)
        self.implicit = discretisation == "implicit"
        self.v = 0.0  # v of eq. (31), sigma' units (sigma domain)
        self.selection = 0.0  # g_k in [-1, 1]: Sgn(sigma) as selected at the last sample
        self.h = 0.0  # s, the last step (0 before the first): the implicit step's h

    def u_n(self, sigma):
        if self.implicit and self.h > 0.0:
            w, self.selection = implicit_sta_step(sigma, self.v, self.h, self.k3, self.k4)
            return self.factor * w
        self.selection = sign(sigma)
        return self.factor * (-self.k3 * math.sqrt(abs(sigma)) * sign(sigma) + self.v)

    def advance(self, sigma, h, outward=0.0):
        """v -= h K4 g over the step h after the sample of sigma, skipped if that winds up (outward)."""
        decrement = h * self.k4 * (self.selection if self.implicit else sign(sigma))
        if not winds_up(outward, -self.factor * decrement):
            self.v -= decrement
        self.h = h

    def save(self):
        return [self.v, self.selection, self.h]

    def restore(self, state):
        self.v, self.selection, self.h = state
