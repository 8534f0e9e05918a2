"""The NPS AUV II's linearised steering and diving planes, eqs. (2)-(5), from the data of nps_auv2.

Steering, x = [v r psi], rudder delta_r (eqs. 2-3):
    [[m - Yv_dot, -Yr_dot], [-Nv_dot, Iz - Nr_dot]] [v' r']
        = [[Yv, Yr - m u0], [Nv, Nr]] [v r] + [Y_dr, N_dr] delta_r,   psi' = r
Diving, x = [q theta z], stern plane delta_s (eqs. 4-5, heave neglected):
    (Iy - Mq_dot) q' = Mq q - zG W theta + M_ds delta_s,   theta' = q,
    z' = depth_sign * u0 * theta
Plants (auv_cosim.plant_fmu.auv_plant), references and controllers build their models from these; the C
twin is vehicle/auv_planes.c.
"""
from auv_cosim.vehicle import nps_auv2


def dimensional(name, primed, rho, u0):
    """Primed coefficient -> SI value, primed * rho/2 * L^k * U^j."""
    k, j = nps_auv2.SCALING[name]
    return primed * 0.5 * rho * nps_auv2.LENGTH ** k * u0 ** j


def _dim(coefficients, rho, u0):
    return {name: dimensional(name, value, rho, u0) for name, value in coefficients.items()}


def steering_matrices(u0=nps_auv2.DESIGN_SPEED, rho=nps_auv2.RHO, coefficients=None):
    """(A_y, b_y) of eq. (3) from the steering coefficients (eq. 2)."""
    c = _dim(coefficients or nps_auv2.STEERING, rho, u0)
    m, iz = nps_auv2.MASS, nps_auv2.IZ
    m11, m12 = m - c["Yv_dot"], -c["Yr_dot"]
    m21, m22 = -c["Nv_dot"], iz - c["Nr_dot"]
    det = m11 * m22 - m12 * m21
    inv = ((m22 / det, -m12 / det), (-m21 / det, m11 / det))
    damping = ((c["Yv"], c["Yr"] - m * u0), (c["Nv"], c["Nr"]))
    control = (c["Y_dr"], c["N_dr"])
    rows = []
    for i in range(2):
        rows.append((
            inv[i][0] * damping[0][0] + inv[i][1] * damping[1][0],
            inv[i][0] * damping[0][1] + inv[i][1] * damping[1][1],
            0.0,
        ))
    b = tuple(inv[i][0] * control[0] + inv[i][1] * control[1] for i in range(2)) + (0.0,)
    return (rows[0], rows[1], (0.0, 1.0, 0.0)), b


def diving_matrices(u0=nps_auv2.DESIGN_SPEED, rho=nps_auv2.RHO, depth_sign=1, coefficients=None):
    """(A_z, b_z) of eq. (5) from the diving coefficients (eq. 4)."""
    c = _dim(coefficients or nps_auv2.DIVING, rho, u0)
    inertia = nps_auv2.IY - c["Mq_dot"]
    a = (
        (c["Mq"] / inertia, -nps_auv2.ZG * nps_auv2.WEIGHT / inertia, 0.0),
        (1.0, 0.0, 0.0),
        (0.0, depth_sign * u0, 0.0),
    )
    return a, (c["M_ds"] / inertia, 0.0, 0.0)
