"""Sliding surfaces by pole placement, in regular form S b = 1 (design time, numpy).

On sigma = S (x - x_r) = 0 the equivalent control (eq. 16) leaves the sliding dynamics
x' = (I - b (S b)^-1 S) A x: one eigenvalue 0 (the direction sigma, which the reaching law -K sigma
handles) and n - 1 sliding poles, which are the zeros of S (sI - A)^-1 b (C. Edwards, S. K. Spurgeon,
"Sliding Mode Control: Theory and Applications", 1998, ch. 3: the sliding motion's poles are the invariant
zeros of (A, b, S)). So S is the row for which
    S adj(sI - A) b = (s - p_1) ... (s - p_(n-1)),
a monic polynomial, which also makes S b = 1: with the Faddeev-LeVerrier terms M_k
(auv_cosim.design.linear) the coefficients are S M_k b, one linear equation per coefficient,
    S [M_0 b, M_1 b, ..., M_(n-1) b] = [1, w_1, ..., w_(n-1)],
solvable when (A, b) is controllable. S b = 1 puts every observer gain in input units: sigma' =
-K sigma + e + u_n with e the lumped disturbance in rad of fin (eq. 18 with S b = 1).

Integral surface (integral_surface): sigma = S (x - x_r) + S_I xi with xi' = x3 - x_r3 is the surface
[S, S_I] of the plane augmented with xi,
    A_I = [[A, 0], [e3^T, 0]],  b_I = [b; 0]   (state (x, xi), order n + 1),
so the same placement gives it n sliding poles, S_I b_I = S b = 1 and the zeros of [S, S_I] (sI - A_I)^-1 b_I
at the poles asked; (A_I, b_I) is controllable when (A, b) is and x3 has no transmission zero at s = 0.
"""
import numpy as np

from auv_cosim.design.errors import DesignError
from auv_cosim.design.linear import adjugate_terms, controllability_matrix


def check_poles(poles, order):
    """The n - 1 sliding poles as a complex array; DesignError unless stable and closed under conjugation."""
    poles = np.asarray(poles, dtype=complex).reshape(-1)
    if poles.size != order - 1:
        raise DesignError(f"poles = {poles.tolist()}: a plane of order {order} needs {order - 1} sliding poles")
    if not np.all(np.isfinite(poles)) or not np.all(poles.real < 0.0):
        raise DesignError(f"poles = {poles.tolist()}: every sliding pole must have a negative real part")
    if not np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj()), rtol=1e-9, atol=0.0):
        raise DesignError(f"poles = {poles.tolist()}: complex poles must come in conjugate pairs (real S)")
    return poles


def sliding_surface(a, b, poles):
    """S with S b = 1 whose sliding dynamics have the given poles (module docstring)."""
    poles = check_poles(poles, b.size)
    controllability = controllability_matrix(a, b)
    if np.linalg.matrix_rank(controllability) < b.size:
        raise DesignError("the plane (A, b) is not controllable: no sliding surface places its poles")
    terms, _ = adjugate_terms(a)
    wanted = np.real(np.poly(poles))
    return np.linalg.solve(np.column_stack([m @ b for m in terms]).T, wanted)


def augmented_plane(a, b):
    """(A_I, b_I): the plane with the integral xi of the tracked state x3 appended (module docstring)."""
    n = b.size
    a_i = np.zeros((n + 1, n + 1))
    a_i[:n, :n] = a
    a_i[n, n - 1] = 1.0
    return a_i, np.append(b, 0.0)


def integral_surface(a, b, poles):
    """(S, S_I) with S b = 1 whose sliding dynamics on the augmented plane have the given n poles."""
    a_i, b_i = augmented_plane(a, b)
    row = sliding_surface(a_i, b_i, poles)
    return row[:-1], float(row[-1])
