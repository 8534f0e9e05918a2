"""The LQI baseline: linear state feedback with integral action and a model feedforward, for one plane of order 3.

    e   = x - x_r                                    tracking error of the state
    xi' = y - y_r = e3                               integral of the tracked output error, y = x3 (heading psi
                                                     on the steering plane, z on the diving plane)
    u_ff = b.(dx_r - A x_r) / (b.b)                  feedforward of the nominal model (A, b)
    u_fb = -Kx e - Ki xi                             feedback (LQR on the plane augmented with xi)
    u    = u_ff + u_fb, clamped to +-u_limit when a limit is set

The feedforward is the least-squares input of dx_r = A x_r + b u: exact when x_r is a
trajectory of the nominal plane (dx_r - A x_r lies along b), which the project's Reference
FMU guarantees (auv_cosim.plant_fmu.reference.model: its x_r are built from the nominal planes).
Then e' = A e + b u_fb on the nominal plane, so the augmented error (e, xi) obeys the
closed loop that auv_cosim.design.lqi designed Kx and Ki for. The tracked output is the
third state: on the benchmark of eq. (32) x3 = x1'' and its integral is x2 + const, so
the law serves the AUV planes only (auv_cosim.design.lqi refuses the benchmark).

Anti-windup by conditional integration (clamping): while the raw demand u_ff + u_fb is
beyond the limit and the increment of xi would push it further out, xi is frozen
(K. J. Astrom and T. Hagglund, "Advanced PID Control", ISA, 2006, sec. 3.5, integrator
windup: conditional integration). Without a limit xi always integrates.

Sampling as the other controllers (auv_cosim.controller_fmu.common.controller): a sample sets the
outputs from the inputs and holds them; advance(h) moves xi by explicit Euler over the
step that follows, xi += h (y - y_r), with the error and demand of that last sample.
"""
import math

from auv_cosim.controller_fmu.common.controller import Controller
from auv_cosim.plant_fmu.common.summation import left_to_right_sum


def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def feedforward_row(a, b):
    """(b / b.b, b^T A / b.b): u_ff = row_dx . dx_r - row_x . x_r; ValueError unless b.b is non-zero and finite."""
    bb = dot3(b, b)
    if not (bb != 0.0 and math.isfinite(bb) and math.isfinite(1.0 / bb)):
        raise ValueError(f"B.B = {bb!r} (B = {tuple(b)}) must be non-zero with a finite inverse: the input must reach "
                         "the plane for the feedforward b.(dx_r - A x_r) / (b.b)")
    inverse = 1.0 / bb
    row_dx = tuple(v * inverse for v in b)
    row_x = tuple(inverse * left_to_right_sum(b[i] * a[i][j] for i in range(3)) for j in range(3))
    if not all(math.isfinite(v) for v in row_dx + row_x):
        raise ValueError(f"B^T A / (B.B) = {row_x} (A = {a}, B = {tuple(b)}) is not finite: A or B too large")
    return row_dx, row_x


def winds_up(demand, push, limit):
    """Conditional integration: True when the demand is beyond +-limit and the integrator's push goes further out."""
    return (demand > limit and push > 0.0) or (demand < -limit and push < 0.0)


class LqiLaw(Controller):
    """u = u_ff - Kx (x - x_r) - Ki xi (see the module docstring); outputs (u, u_ff, u_fb, xi)."""

    def __init__(self, a, b, kx, ki, u_limit=None):
        """a: nominal A (3x3), b: nominal input vector, kx: (Kx1, Kx2, Kx3), ki: Ki; u_limit: None or > 0."""
        self._row_dx, self._row_x = feedforward_row(a, b)
        self.kx, self.ki = tuple(kx), ki
        self.u_limit = u_limit
        self.xi = 0.0  # integral of y - y_r since the start [unit of x3 times s]
        self.error = 0.0  # y - y_r at the last sample [unit of x3]
        self.demand = 0.0  # u_ff + u_fb at the last sample, before the limit [input unit]
        self.u_ff = self.u_fb = self.u = 0.0

    def sample(self, inputs):
        x1, x2, x3, xr1, xr2, xr3, dxr1, dxr2, dxr3 = inputs
        (f1, f2, f3), (g1, g2, g3) = self._row_dx, self._row_x
        k1, k2, k3 = self.kx
        e3 = x3 - xr3
        self.u_ff = f1 * dxr1 + f2 * dxr2 + f3 * dxr3 - (g1 * xr1 + g2 * xr2 + g3 * xr3)
        self.u_fb = -(k1 * (x1 - xr1) + k2 * (x2 - xr2) + k3 * e3) - self.ki * self.xi
        self.error = e3
        demand = self.u_ff + self.u_fb
        self.demand = demand
        limit = self.u_limit
        if limit is not None:
            demand = limit if demand > limit else -limit if demand < -limit else demand
        self.u = demand
        return self.u, self.u_ff, self.u_fb, self.xi

    def advance(self, h):
        increment = h * self.error
        if self.u_limit is not None and winds_up(self.demand, -self.ki * increment, self.u_limit):
            return
        self.xi += increment

    def save(self):
        return {"xi": self.xi, "error": self.error, "demand": self.demand}

    def restore(self, state):
        self.xi, self.error, self.demand = state["xi"], state["error"], state["demand"]
