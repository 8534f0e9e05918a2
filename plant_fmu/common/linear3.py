"""Three-state linear plants with exact zero-order-hold discretisation.

Plain floats and tuples, no numpy: a do_step of a 3-state plant must not
allocate arrays. ``expm`` is the matrix exponential by scaling and squaring of
a Taylor series, accurate to rounding for the small, well-conditioned matrices
of this project (checked against scipy in the tests).
"""
import math

from auv_cosim.plant_fmu.common.summation import left_to_right_sum


def matmul(a, b):
    """Product of two square matrices given as tuples of row tuples."""
    n = len(a)
    return tuple(
        tuple(left_to_right_sum(a[i][k] * b[k][j] for k in range(n)) for j in range(n)) for i in range(n)
    )


def matvec(a, x):
    return tuple(left_to_right_sum(a_ij * x_j for a_ij, x_j in zip(row, x)) for row in a)


def expm(a):
    """Matrix exponential e^a of a small square matrix (tuple of row tuples)."""
    n = len(a)
    norm = max(left_to_right_sum(abs(v) for v in row) for row in a)
    if not math.isfinite(norm):
        raise ValueError(f"matrix exponential of a matrix with norm {norm!r}: not finite (A h overflows)")
    squarings = max(0, int(math.ceil(math.log2(norm / 0.25)))) if norm > 0.25 else 0
    scale = 2.0 ** -squarings
    a_scaled = tuple(tuple(v * scale for v in row) for row in a)
    identity = tuple(tuple(1.0 if i == j else 0.0 for j in range(n)) for i in range(n))
    result = identity
    term = identity
    for k in range(1, 20):
        term = tuple(tuple(v / k for v in row) for row in matmul(term, a_scaled))
        result = tuple(tuple(r + t for r, t in zip(rr, tr)) for rr, tr in zip(result, term))
    for _ in range(squarings):
        result = matmul(result, result)
    return result


def zoh_discretise(a, inputs, h):
    """Exact discretisation of x' = A x + sum_i b_i w_i with w_i held over h.

    Returns (Phi, gammas) with Phi = e^(A h) and gamma_i = int_0^h e^(A s) ds b_i,
    from the exponential of the augmented matrix [[A, I], [0, 0]] h.
    """
    n = len(a)
    augmented = tuple(
        tuple(a[i][j] * h for j in range(n)) + tuple(h if i == j else 0.0 for j in range(n))
        for i in range(n)
    ) + tuple(tuple(0.0 for _ in range(2 * n)) for _ in range(n))
    e = expm(augmented)
    phi = tuple(tuple(e[i][j] for j in range(n)) for i in range(n))
    psi = tuple(tuple(e[i][n + j] for j in range(n)) for i in range(n))
    return phi, tuple(matvec(psi, b) for b in inputs)


class LinearPlant3:
    """x' = A x + b_u u + b_d d for a 3-state plant, inputs held over each step.

    The state advances by the exact zero-order-hold map x+ = Phi x + g_u u + g_d d,
    so any communication step size is integrated without error; the map is
    recomputed only when the step size changes.
    """

    def __init__(self, a, b_u, b_d, x0):
        self.a = tuple(tuple(float(v) for v in row) for row in a)
        self.b_u = tuple(float(v) for v in b_u)
        self.b_d = tuple(float(v) for v in b_d)
        self.x1, self.x2, self.x3 = (float(v) for v in x0)
        self._h = None

    def _prepare(self, h):
        phi, (g_u, g_d) = zoh_discretise(self.a, (self.b_u, self.b_d), h)
        (self._p11, self._p12, self._p13), (self._p21, self._p22, self._p23), (
            self._p31, self._p32, self._p33) = phi
        self._gu1, self._gu2, self._gu3 = g_u
        self._gd1, self._gd2, self._gd3 = g_d
        self._h = h

    def step(self, u, d, h):
        """Advance the state over one interval of length h with u and d held."""
        if h != self._h:
            self._prepare(h)
        x1, x2, x3 = self.x1, self.x2, self.x3
        self.x1 = self._p11 * x1 + self._p12 * x2 + self._p13 * x3 + self._gu1 * u + self._gd1 * d
        self.x2 = self._p21 * x1 + self._p22 * x2 + self._p23 * x3 + self._gu2 * u + self._gd2 * d
        self.x3 = self._p31 * x1 + self._p32 * x2 + self._p33 * x3 + self._gu3 * u + self._gd3 * d
