"""The nonlinear 6-DOF NPS AUV II (Healey & Lienard 1993) with the ocean current as moving water.

Port of MSS ``VESSELS/npsauv.m``, revision of 2019-08-01 (cybergalactic/MSS commit
b661a212e90914c7357807173d50fba2b07884f0), following the project's design note
docs/design/nonlinear-npsauv.md (sections in brackets below). The coefficient
table, the file's rounded inverse mass matrix and the term-by-term equations are
derived from MIT-licensed code:

    MSS (Marine Systems Simulator), MIT License, Copyright (c) 2004, 2023 Thor I. Fossen;
    npsauv.m by T. Lauvdal (1994), revised by T. I. Fossen, G. Antonelli, A. Sundaresan
    and D. Hansch.

    Permission is hereby granted, free of charge, to any person obtaining a copy of this
    software and associated documentation files (the "Software"), to deal in the Software
    without restriction, including without limitation the rights to use, copy, modify,
    merge, publish, distribute, sublicense, and/or sell copies of the Software, and to
    permit persons to whom the Software is furnished to do so, subject to the following
    conditions: The above copyright notice and this permission notice shall be included in
    all copies or substantial portions of the Software. THE SOFTWARE IS PROVIDED "AS IS",
    WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED, INCLUDING BUT NOT LIMITED TO THE
    WARRANTIES OF MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN
    NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
    LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM, OUT OF OR
    IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE SOFTWARE.

State (12, NED, zyx Euler angles; nu is the velocity over ground in BODY) [1]:
    s = [u v w p q r | x y z | phi theta psi]   (m/s, rad/s, m, rad)
Equations of motion, written in the water-relative velocity nu_r [2, 2.6]:
    M d/dt nu_r = tau(nu_r, Theta, fins, n)       (forces of [2.2]-[2.4], M of [2.1])
    d/dt nu     = d/dt nu_r - omega x nu_c,        nu_c = R(Theta)^T v_c^n, nu_r = nu - nu_c
    d/dt p_n    = R(Theta) nu[0:3],   d/dt Theta = T(Theta) nu[3:6]            [2.5]
with the water velocity v_c^n = [Vc cos(beta_c), Vc sin(beta_c), wc] constant in NED over a
communication step (beta_c: the direction the water flows towards). For a current constant
in NED this is exact: m (d/dt v + omega x v) with v = v_r + nu_c equals
m (d/dt v_r + omega x v_r), so the vehicle sees only the water-relative motion (Galilean
invariance) [2]. With no current nu_r = nu and this is the 2019 file.

Two variants [0.1]:
- "corrected" (default): the exact inverse of M, and the cross-flow drag made consistent
  [2.4]: force opposing the local cross-flow (fix E, MSS issue #73: the 2019 heave term
  pushed the vehicle along w), the pitch moment with the same local velocity w - x q as the
  force (fix E2), the weights Cdy Hx and Cdz Bx of MSS 2024+ (fix D), a midpoint rule over
  exactly the hull length -L/2..L/2 and a guarded division at every station (fix D).
- "mss2019": the 2019 file term by term, for regression against MATLAB: its rounded,
  hard-coded M^-1 (valid for the file's mass matrix only, so the added-mass derivatives,
  rho and the uncertainty must leave M as in the file), its drag weights 0.5*0.6 and 0.6,
  11 stations of L/10 (1.1 L), computed only when the cross-flow at x = 0 is non-zero, and
  its signs (+Cz, (w + x q) in the pitch moment). Where the file divides 0/0 (a station
  with no cross-flow while the one at x = 0 has some), the limit 0 is used, not NaN.
Both keep the fixes the 2019 file already carries: the heave restoring force
+(W - B) cos(theta) cos(phi) (A, 2003), Mwn w u (B, 2014), the strip integral over
-L/2..L/2 (C, 2019), and the rigid-body signs of 2019 (-m(v p - u q ...) in heave; F: the
MSS rewrite of 2024 flipped them).
Both use nu_r in every hydrodynamic, fin, propeller and drag term, the advance ratio
eta = 0.012 n / u_r included (item H: MSS 2024+ takes the over-ground u there), and the
full rotation nu_c = R^T v_c^n with d/dt nu_c = -omega x nu_c (MSS 2024+: yaw only).
Other guards, both variants: the advance ratio divides by u, so |u_r| is
held at >= 1e-10 m/s there (MSS 2024 adds 1e-10; the file gives NaN at u = 0), and
Ct + 1 >= 0 under the square root (negative only for eta < -2.98, reverse thrust) [2.3].
The fin and shaft limits of the file (|delta| <= 20 deg, |n| <= 1500 rpm) are applied by
the plant model (NpsAuvModel), the fins only when asked, or through a fin actuator.
Known limitation kept from the file: with the propeller off (eta = 0) the surge term
r2 Cd0 u^2 (|eta| eta - 1) = -r2 Cd0 u^2 opposes forward motion only; a vehicle moving
backwards is pushed further back.

Why one file of about 610 lines: one file per vehicle (as PythonVehicleSimulator keeps its vehicles), so
that the coefficient table, the mass matrix and the equations that use them are read side by side.
"""
import math
import random

from auv_cosim.fmi.checks import INPUTS_MUST_BE_FINITE, require_finite
from auv_cosim.vehicle import nps_auv2
from auv_cosim.plant_fmu.common.fin_actuator import FinActuator
from auv_cosim.plant_fmu.common.plant import Plant
from auv_cosim.plant_fmu.common.summation import left_to_right_sum

# -- the vehicle: npsauv.m (2019) [1]; the values the linear planes share come from nps_auv2 ------
LENGTH = nps_auv2.LENGTH  # L = 5.3 m
MASS = nps_auv2.MASS  # m = 5454.54 kg
WEIGHT = nps_auv2.WEIGHT  # W = 53400 N
BUOYANCY = nps_auv2.WEIGHT  # B = W = 53400 N: neutrally buoyant (npsauv.m)
CG = (0.0, 0.0, nps_auv2.ZG)  # r_G = [xG yG zG] = [0 0 0.061] m, from the body origin (the CB)
CB = (0.0, 0.0, 0.0)  # r_B = [xB yB zB] m
INERTIA = (2038.0, nps_auv2.IY, nps_auv2.IZ)  # Ix, Iy, Iz kg m^2 (npsauv.m)
PRODUCTS_OF_INERTIA = (-13.58, -13.58, -13.58)  # Ixy, Iyz, Ixz kg m^2 (npsauv.m)
RHO = nps_auv2.RHO  # water density of the data set, 1000 kg/m^3
DESIGN_SPEED = nps_auv2.DESIGN_SPEED  # u0 = 1.8288 m/s (6 ft/s), the trim speed
FIN_LIMIT = nps_auv2.FIN_LIMIT  # 0.349 rad = 20 deg, max_ui(1..5) of npsauv.m

# -- propeller [2.3] ------------------------------------------------------------------------
ADVANCE_GAIN = 0.012  # m/rad: eta = 0.012 n / u with n in rad/s (npsauv.m "prop")
THRUST_GAIN = 0.008  # Ct = 0.008 L^2 |eta| eta / 2 (npsauv.m)
CD0 = 0.00385  # Cd0: surge drag / propeller coefficient, Xprop = Cd0 (|eta| eta - 1) (npsauv.m)
N_MAX = 1500.0 * 2.0 * math.pi / 60.0  # rad/s: |n| <= 1500 rpm, max_ui(6) of npsauv.m
# Trim [3]: straight and level at u0 needs eta = 1, n0 = u0 / 0.012 = 152.4 rad/s = 1455.31 rpm
TRIM_SPEED = DESIGN_SPEED / ADVANCE_GAIN  # rad/s
MIN_ADVANCE_SPEED = 1e-10  # m/s: |u_r| floor in eta = 0.012 n / u_r (MSS 2024 adds 1e-10)

# -- cross-flow drag [2.4] -------------------------------------------------------------------
CDY, CDZ = 0.5, 0.6  # sway and heave cross-flow drag coefficients (npsauv.m, used by MSS 2024+)
HULL_HEIGHT = HULL_BREADTH = 0.53  # m, Hx and Bx: average height and width of the hull (MSS 2024+)
DRAG_STRIPS = 20  # midpoint strips over -L/2..L/2 ("20 strips is plenty", design note 2.4)
MSS2019_STATIONS = 11  # x = -L/2:L/10:L/2 of the 2019 file (1.1 L)
MSS2019_WEIGHTS = (0.5 * 0.6, 0.6)  # the 2019 file's (0.5*0.6*v_l^2 + 0.6*w_l^2) (item D)
MIN_CROSS_FLOW_SQUARED = 1e-24  # m^2/s^2: a station with U_cf below 1e-12 m/s contributes no drag

VARIANTS = ("corrected", "mss2019")
MAX_SUBSTEPS = 10_000  # RK4 substeps per communication step (100 s at 0.01 s); more are refused
STATES = ("u", "v", "w", "p", "q", "r", "x", "y", "z", "phi", "theta", "psi")
FINS = ("delta_r", "delta_s", "delta_b", "delta_bp", "delta_bs")  # rudder, stern, bow (top/bottom, port, starboard)
INPUTS = (*FINS, "n", "Vc", "beta_c", "wc")

# Hydrodynamic derivatives, Healey-Lienard primed (non-dimensional) values, all 94 exactly as written in
# MSS VESSELS/npsauv.m of 2019-08-01 (commit b661a21; MIT licence, (c) 2004 T. I. Fossen), same names and
# order. Muq is Mq' and Muw is Mw'; the names ending in n multiply the propeller factor eps [2.3].
COEFFICIENTS = {
    "Xpp": 7.0e-3, "Xqq": -1.5e-2, "Xrr": 4.0e-3, "Xpr": 7.5e-4,
    "Xudot": -7.6e-3, "Xwq": -2.0e-1, "Xvp": -3.0e-3, "Xvr": 2.0e-2,
    "Xqds": 2.5e-2, "Xqdb2": -1.3e-3, "Xrdr": -1.0e-3, "Xvv": 5.3e-2,
    "Xww": 1.7e-1, "Xvdr": 1.7e-3, "Xwds": 4.6e-2, "Xwdb2": 0.5e-2,
    "Xdsds": -1.0e-2, "Xdbdb2": -4.0e-3, "Xdrdr": -1.0e-2, "Xqdsn": 2.0e-3,
    "Xwdsn": 3.5e-3, "Xdsdsn": -1.6e-3,
    "Ypdot": 1.2e-4, "Yrdot": 1.2e-3, "Ypq": 4.0e-3, "Yqr": -6.5e-3,
    "Yvdot": -5.5e-2, "Yp": 3.0e-3, "Yr": 3.0e-2, "Yvq": 2.4e-2,
    "Ywp": 2.3e-1, "Ywr": -1.9e-2, "Yv": -1.0e-1, "Yvw": 6.8e-2,
    "Ydr": 2.7e-2,
    "Zqdot": -6.8e-3, "Zpp": 1.3e-4, "Zpr": 6.7e-3, "Zrr": -7.4e-3,
    "Zwdot": -2.4e-1, "Zq": -1.4e-1, "Zvp": -4.8e-2, "Zvr": 4.5e-2,
    "Zw": -3.0e-1, "Zvv": -6.8e-2, "Zds": -7.3e-2, "Zdb2": -1.3e-2,
    "Zqn": -2.9e-3, "Zwn": -5.1e-3, "Zdsn": -1.0e-2,
    "Kpdot": -1.0e-3, "Krdot": -3.4e-5, "Kpq": -6.9e-5, "Kqr": 1.7e-2,
    "Kvdot": 1.2e-4, "Kp": -1.1e-2, "Kr": -8.4e-4, "Kvq": -5.1e-3,
    "Kwp": -1.3e-4, "Kwr": 1.4e-2, "Kv": 3.1e-3, "Kvw": -1.9e-1,
    "Kdb2": 0.0, "Kpn": -5.7e-4, "Kprop": 0.0,
    "Mqdot": -1.7e-2, "Mpp": 5.3e-5, "Mpr": 5.0e-3, "Mrr": 2.9e-3,
    "Mwdot": -6.8e-3, "Muq": -6.8e-2, "Mvp": 1.2e-3, "Mvr": 1.7e-2,
    "Muw": 1.0e-1, "Mvv": -2.6e-2, "Mds": -4.1e-2, "Mdb2": 3.5e-3,
    "Mqn": -1.6e-3, "Mwn": -2.9e-3, "Mdsn": -5.2e-3,
    "Npdot": -3.4e-5, "Nrdot": -3.4e-3, "Npq": -2.1e-2, "Nqr": 2.7e-3,
    "Nvdot": 1.2e-3, "Np": -8.4e-4, "Nr": -1.6e-2, "Nvq": -1.0e-2,
    "Nwp": -1.7e-2, "Nwr": 7.4e-3, "Nv": -7.4e-3, "Nvw": -2.7e-2,
    "Ndr": -1.3e-2, "Nprop": 0.0,
}

# The 2019 file's hard-coded M^-1, rounded to four digits (row: d/dt of u v w p q r; column: the X Y Z K M N
# it multiplies), exactly as written in npsauv.m (design note 2.1; the exact inverse differs by 1.3e-4 of the
# largest entry). Used by the "mss2019" variant only.
MSS2019_INVERSE = (
    (1.662e-4, 1.846e-10, 1.303e-7, 3.726e-9, -1.132e-6, 7.320e-10),
    (1.846e-10, 1.052e-4, 3.843e-10, 9.638e-6, -3.340e-9, 2.368e-6),
    (1.303e-7, 3.843e-10, 4.315e-5, 7.757e-9, -2.357e-6, 1.524e-9),
    (3.726e-9, 9.638e-6, 7.757e-9, 2.431e-4, -6.742e-8, -7.740e-7),
    (-1.132e-6, -3.340e-9, -2.357e-6, -6.742e-8, 2.049e-5, -1.324e-8),
    (7.320e-10, 2.368e-6, 1.524e-9, -7.740e-7, -1.324e-8, 4.838e-5),
)


def uncertainty_factors(p, seed=0):
    """Factor (1 + p_i) for every hydrodynamic derivative of COEFFICIENTS, as AuvPlant's (plant_fmu/auv_plant/model.py).

    seed == 0: every coefficient scaled by exactly (1 + p). seed > 0: p_i = p * U(-1, 1) drawn per
    coefficient, in the order of COEFFICIENTS, from Python's Mersenne Twister.
    """
    if seed == 0:
        return {name: 1.0 + p for name in COEFFICIENTS}
    rng = random.Random(seed)
    return {name: 1.0 + p * rng.uniform(-1.0, 1.0) for name in COEFFICIENTS}


def prime_scales(rho, length=LENGTH):
    """(r2, r3, r4, r5) = rho L^k / 2, k = 2..5: the Healey-Lienard prime scaling [1]."""
    half = 0.5 * rho
    return tuple(half * length ** k for k in (2, 3, 4, 5))


def mass_matrix(c, rho):
    """M = M_RB + M_A (6x6, rows X Y Z K M N, columns u v w p q r) of the coefficients c at density rho [2.1].

    M_RB = [[m I3, -m S(r_G)], [m S(r_G), I_g]]; M_A = -r3 T D T with D the ...dot derivatives and
    T = diag(1, 1, 1, L, L, L), so an added mass -r_k X_dot carries r2..r5 as its units need.
    """
    r2, r3, r4, r5 = prime_scales(rho)
    m, (xg, yg, zg) = MASS, CG
    ix, iy, iz = INERTIA
    ixy, iyz, ixz = PRODUCTS_OF_INERTIA
    rigid = (
        (m, 0.0, 0.0, 0.0, m * zg, -m * yg),
        (0.0, m, 0.0, -m * zg, 0.0, m * xg),
        (0.0, 0.0, m, m * yg, -m * xg, 0.0),
        (0.0, -m * zg, m * yg, ix, -ixy, -ixz),
        (m * zg, 0.0, -m * xg, -ixy, iy, -iyz),
        (-m * yg, m * xg, 0.0, -ixz, -iyz, iz),
    )
    added = (
        (-r3 * c["Xudot"], 0.0, 0.0, 0.0, 0.0, 0.0),
        (0.0, -r3 * c["Yvdot"], 0.0, -r4 * c["Ypdot"], 0.0, -r4 * c["Yrdot"]),
        (0.0, 0.0, -r3 * c["Zwdot"], 0.0, -r4 * c["Zqdot"], 0.0),
        (0.0, -r4 * c["Kvdot"], 0.0, -r5 * c["Kpdot"], 0.0, -r5 * c["Krdot"]),
        (0.0, 0.0, -r4 * c["Mwdot"], 0.0, -r5 * c["Mqdot"], 0.0),
        (0.0, -r4 * c["Nvdot"], 0.0, -r5 * c["Npdot"], 0.0, -r5 * c["Nrdot"]),
    )
    return tuple(tuple(a + b for a, b in zip(rigid_row, added_row)) for rigid_row, added_row in zip(rigid, added))


def _check_positive_definite(matrix):
    """ValueError unless the symmetric part of matrix is positive definite (Cholesky): kinetic energy > 0."""
    n = len(matrix)
    sym = [[0.5 * (matrix[i][j] + matrix[j][i]) for j in range(n)] for i in range(n)]
    lower = [[0.0] * n for _ in range(n)]
    for j in range(n):
        pivot = sym[j][j] - left_to_right_sum(lower[j][k] * lower[j][k] for k in range(j))
        if not (pivot > 0.0 and math.isfinite(pivot)):
            raise ValueError(f"the mass matrix M = M_RB + M_A is not positive definite (pivot {j + 1} = {pivot!r}): "
                             "the added-mass derivatives (...dot) or rho give a non-positive kinetic energy")
        lower[j][j] = math.sqrt(pivot)
        for i in range(j + 1, n):
            lower[i][j] = (sym[i][j] - left_to_right_sum(lower[i][k] * lower[j][k] for k in range(j))) / lower[j][j]


def inverse(matrix):
    """The inverse of a small square matrix by Gauss-Jordan elimination with partial pivoting."""
    n = len(matrix)
    rows = [list(row) + [1.0 if i == j else 0.0 for j in range(n)] for i, row in enumerate(matrix)]
    for col in range(n):
        pivot = max(range(col, n), key=lambda i: abs(rows[i][col]))
        rows[col], rows[pivot] = rows[pivot], rows[col]
        scale = rows[col][col]
        rows[col] = [v / scale for v in rows[col]]
        for i in range(n):
            if i != col and rows[i][col] != 0.0:
                factor = rows[i][col]
                rows[i] = [a - factor * b for a, b in zip(rows[i], rows[col])]
    return tuple(tuple(row[n:]) for row in rows)


def _mss2019_mass_check(c, rho):
    """ValueError unless M of (c, rho) is the 2019 file's M, the only one its rounded inverse belongs to."""
    file_matrix = mass_matrix(COEFFICIENTS, RHO)
    for i, (row, file_row) in enumerate(zip(mass_matrix(c, rho), file_matrix)):
        for j, (value, file_value) in enumerate(zip(row, file_row)):
            if abs(value - file_value) > 1e-12 * abs(file_value):
                raise ValueError(f"variant = 'mss2019' multiplies by the 2019 file's rounded M^-1, the inverse of "
                                 f"the file's mass matrix only; here M[{'XYZKMN'[i]}][{'uvwpqr'[j]}] = {value:.6g} "
                                 f"instead of {file_value:.6g} (rho, uncertainty or an added-mass derivative "
                                 "changed): use variant = 'corrected'")


class NpsAuvDynamics:
    """The right-hand side of the 12 state equations for one set of coefficients, rho and variant.

    ``derivatives(s, held)`` -> d/dt s for the state s (12 floats, STATES) and the held inputs
    ``held = (delta_r, delta_s, delta_b, delta_bp, delta_bs, n [rad/s], vcx, vcy, vcz [m/s, NED])``
    (see ``held_inputs``). Every constant product is formed once here; a call allocates only its
    result tuple.
    """

    def __init__(self, coefficients=None, rho=RHO, variant="corrected", drag=(CDY, CDZ, HULL_HEIGHT, HULL_BREADTH),
                 cd0=CD0):
        if variant not in VARIANTS:
            raise ValueError(f"variant = {variant!r} is not one of {', '.join(VARIANTS)}")
        c = dict(COEFFICIENTS if coefficients is None else coefficients)
        self.variant = variant
        try:
            matrix = mass_matrix(c, rho)
            finite = all(math.isfinite(v) for row in matrix for v in row)
        except OverflowError:
            finite = False
        if not finite:
            raise ValueError(f"rho = {rho!r}: the mass matrix overflows floating point")
        _check_positive_definite(matrix)
        if variant == "mss2019":
            _mss2019_mass_check(c, rho)
            self.inverse_mass = MSS2019_INVERSE
            self._crossflow = self._crossflow_mss2019
        else:
            self.inverse_mass = inverse(matrix)
            self._crossflow = self._crossflow_corrected
        self.mass = matrix
        self._constants(c, rho, cd0)
        self._drag_stations(rho, drag)
        constants = (self.propeller, self.rigid, self.surge, self.sway, self.heave, self.roll, self.pitch, self.yaw,
                     (self.drag_weight, self.drag_cy, self.drag_cz), *self.inverse_mass)
        for value in (v for group in constants for v in group):
            if not math.isfinite(value):
                raise ValueError(f"rho = {rho!r} with these coefficients: a force coefficient overflows floating "
                                 "point")

    # -- constants -------------------------------------------------------------------------------
    def _constants(self, c, rho, cd0):
        """The dimensional products of the force equations [2.2], [2.3], one tuple per equation, each entry
        named after the term it multiplies (x_vr: the v r term of X)."""
        r2, r3, r4, r5 = prime_scales(rho)
        m, (xg, yg, zg), (xb, yb, zb) = MASS, CG, CB
        mp = m / r3  # m' = m / (rho L^3 / 2), the file's "m" in the surge equation
        ix, iy, iz = INERTIA
        self.r2, self.r3, self.r4 = r2, r3, r4
        ct_gain = THRUST_GAIN * LENGTH * LENGTH / 2.0  # Ct = ct_gain |eta| eta; Ct1 = ct_gain
        self.propeller = (r2 * cd0, ct_gain, 1.0 / (math.sqrt(ct_gain + 1.0) - 1.0))  # r2 Cd0, Ct1, 1/(sqrt(Ct1+1)-1)
        # m, r_G, the products of inertia, Iy - Iz, Iz - Ix, Ix - Iy, W - B, xG W - xB B, yG W - yB B, zG W - zB B
        self.rigid = (m, xg, yg, zg, *PRODUCTS_OF_INERTIA, iy - iz, iz - ix, ix - iy, WEIGHT - BUOYANCY,
                      xg * WEIGHT - xb * BUOYANCY, yg * WEIGHT - yb * BUOYANCY, zg * WEIGHT - zb * BUOYANCY)
        # X: r3[(m'+Xvr) v r + (Xwq-m') w q + Xvp v p] + r4[(m'xG/L+Xqq) q^2 + (m'xG/L+Xrr) r^2 - m'yG/L p q
        #    + (Xpr - m'zG/L) p r + Xpp p^2] + r2[Xvv v^2 + Xww w^2]
        self.surge = (r3 * (mp + c["Xvr"]), r3 * (c["Xwq"] - mp), r3 * c["Xvp"], r4 * (mp * xg / LENGTH + c["Xqq"]),
                      r4 * (mp * xg / LENGTH + c["Xrr"]), -r4 * mp * yg / LENGTH, r4 * (c["Xpr"] - mp * zg / LENGTH),
                      r4 * c["Xpp"], r2 * c["Xvv"], r2 * c["Xww"])
        # Y: r2[Yv u v + Yvw v w] + r3[Yp u p + Yr u r + Yvq v q + Ywp w p + Ywr w r] + r4[Ypq p q + Yqr q r]
        self.sway = (r2 * c["Yv"], r2 * c["Yvw"], *(r3 * c[k] for k in ("Yp", "Yr", "Yvq", "Ywp", "Ywr")),
                     r4 * c["Ypq"], r4 * c["Yqr"])
        # Z: r2[Zw w u + Zvv v^2] + r3[Zq u q + Zvp v p + Zvr v r] + r4[Zpp p^2 + Zpr p r + Zrr r^2]
        self.heave = (r2 * c["Zw"], r2 * c["Zvv"], r3 * c["Zq"], r3 * c["Zvp"], r3 * c["Zvr"], r4 * c["Zpp"],
                      r4 * c["Zpr"], r4 * c["Zrr"])
        # K: r3[Kv u v + Kvw v w] + r4[Kp u p + Kr u r + Kvq v q + Kwp w p + Kwr w r] + r5[Kpq p q + Kqr q r]
        self.roll = (r3 * c["Kv"], r3 * c["Kvw"], *(r4 * c[k] for k in ("Kp", "Kr", "Kvq", "Kwp", "Kwr")),
                     r5 * c["Kpq"], r5 * c["Kqr"])
        # M: r3[Muw u w + Mvv v^2] + r4[Muq u q + Mvp v p + Mvr v r] + r5[Mpp p^2 + Mpr p r + Mrr r^2]
        self.pitch = (r3 * c["Muw"], r3 * c["Mvv"], r4 * c["Muq"], r4 * c["Mvp"], r4 * c["Mvr"], r5 * c["Mpp"],
                      r5 * c["Mpr"], r5 * c["Mrr"])
        # N: r3[Nv u v + Nvw v w] + r4[Np u p + Nr u r + Nvq v q + Nwp w p + Nwr w r] + r5[Npq p q + Nqr q r]
        self.yaw = (r3 * c["Nv"], r3 * c["Nvw"], *(r4 * c[k] for k in ("Np", "Nr", "Nvq", "Nwp", "Nwr")),
                    r5 * c["Npq"], r5 * c["Nqr"])
        self.c = c  # the fin and propeller terms depend on the held inputs: see fin_terms

    def fin_terms(self, delta_r, delta_s, delta_b, delta_bp, delta_bs):
        """The constants of tau1..tau6 [2.3] for the fins held over a step (each multiplies the named product).

        Returns (X: u r, u q, u v, u w, u^2, u q eps, u w eps, u^2 eps; Y: u^2; Z: u^2, u q eps, u w eps,
        u^2 eps; K: u p eps, u^3, u^2; M: u q eps, u w eps, u^2 eps, u^2; N: u^2).
        """
        c, r2, r3, r4 = self.c, self.r2, self.r3, self.r4
        bow = delta_bp + delta_bs
        return (
            r3 * c["Xrdr"] * delta_r, r3 * (c["Xqds"] * delta_s + c["Xqdb2"] * bow), r2 * c["Xvdr"] * delta_r,
            r2 * (c["Xwds"] * delta_s + c["Xwdb2"] * bow),
            r2 * (c["Xdsds"] * delta_s * delta_s + c["Xdbdb2"] * delta_b * delta_b + c["Xdrdr"] * delta_r * delta_r),
            r3 * c["Xqdsn"] * delta_s, r2 * c["Xwdsn"] * delta_s, r2 * c["Xdsdsn"] * delta_s * delta_s,
            r2 * c["Ydr"] * delta_r,
            r2 * (c["Zds"] * delta_s + c["Zdb2"] * bow), r3 * c["Zqn"], r2 * c["Zwn"], r2 * c["Zdsn"] * delta_s,
            r4 * c["Kpn"], r3 * c["Kprop"], r3 * c["Kdb2"] * bow,
            r4 * c["Mqn"], r3 * c["Mwn"], r3 * c["Mdsn"] * delta_s, r3 * (c["Mds"] * delta_s + c["Mdb2"] * bow),
            r3 * (c["Nprop"] + c["Ndr"] * delta_r),
        )

    def _drag_stations(self, rho, drag):
        """Stations x_k and weights of the strip integral [2.4], with rho/2 folded into the weights."""
        cdy, cdz, height, breadth = drag
        if self.variant == "mss2019":
            step = LENGTH / 10.0
            self.stations = tuple(-LENGTH / 2.0 + k * step for k in range(MSS2019_STATIONS))
            self.drag_weight = 0.5 * rho * step
            self.drag_cy, self.drag_cz = MSS2019_WEIGHTS
        else:
            step = LENGTH / DRAG_STRIPS
            self.stations = tuple(-LENGTH / 2.0 + (k + 0.5) * step for k in range(DRAG_STRIPS))
            self.drag_weight = 0.5 * rho * step
            self.drag_cy, self.drag_cz = cdy * height, cdz * breadth

    # -- cross-flow drag [2.4]: (Y_cf, Z_cf, M_cf, N_cf) ----------------------------------------------
    def _crossflow_corrected(self, v, w, q, r):
        """Force opposing the local cross-flow v_l = v + x r, w_l = w - x q at every station:
        dF = -(rho/2) D (v_l, w_l) / U_cf dx, D = cy v_l^2 + cz w_l^2, dM = -x dF_z, dN = +x dF_y."""
        cy, cz, sqrt, floor = self.drag_cy, self.drag_cz, math.sqrt, MIN_CROSS_FLOW_SQUARED
        fy = fz = my = nz = 0.0
        for x in self.stations:
            vl = v + x * r
            wl = w - x * q
            square = vl * vl + wl * wl
            if square > floor:
                f = (cy * vl * vl + cz * wl * wl) / sqrt(square)
                sway, heave = f * vl, f * wl
                fy += sway
                fz += heave
                my += heave * x
                nz += sway * x
        k = self.drag_weight
        return -k * fy, -k * fz, k * my, -k * nz

    def _crossflow_mss2019(self, v, w, q, r):
        """The 2019 file's loops: Y -= rho/2 Cy, Z += rho/2 Cz, M -= rho/2 Cm (with w + x q), N -= rho/2 Cn,
        all zero when the cross-flow at x = 0 is zero."""
        if v * v + w * w == 0.0:  # the file's "if ~(Ucf == 0)" at xL = 0
            return 0.0, 0.0, 0.0, 0.0
        cy, cz = self.drag_cy, self.drag_cz
        fy = fz = my = nz = 0.0
        for x in self.stations:
            vl = v + x * r
            wl = w - x * q
            square = vl * vl + wl * wl
            if square > 0.0:  # the file's 0/0 (NaN) at a station with no cross-flow: its limit, 0
                f = (cy * vl * vl + cz * wl * wl) / math.sqrt(square)
                fy += f * vl
                fz += f * wl
                my += f * (w + x * q) * x
                nz += f * vl * x
        k = self.drag_weight
        return -k * fy, k * fz, -k * my, -k * nz

    # -- the right-hand side ----------------------------------------------------------------------
    def derivatives(self, s, held, fins):
        """d/dt s [2], [2.5], [2.6] for the state s, the held inputs (held_inputs) and their fin_terms."""
        u, v, w, p, q, r, _, _, _, phi, theta, psi = s
        n, vcx, vcy, vcz = held[5:]
        cphi, sphi = math.cos(phi), math.sin(phi)
        cth, sth = math.cos(theta), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        # R(Theta), BODY -> NED, zyx [2.5]
        r11, r12, r13 = cpsi * cth, cpsi * sth * sphi - spsi * cphi, spsi * sphi + cpsi * cphi * sth
        r21, r22, r23 = spsi * cth, cpsi * cphi + sphi * sth * spsi, sth * spsi * cphi - cpsi * sphi
        r31, r32, r33 = -sth, cth * sphi, cth * cphi
        # the current in BODY, nu_c = R^T v_c^n, and the water-relative velocity [2.6]
        uc = r11 * vcx + r21 * vcy + r31 * vcz
        vc = r12 * vcx + r22 * vcy + r32 * vcz
        wc = r13 * vcx + r23 * vcy + r33 * vcz
        ur, vr, wr = u - uc, v - vc, w - wc
        fx, fy, fz, mx, my, mz = self.forces(ur, vr, wr, p, q, r, cphi, sphi, cth, sth, n, fins)
        acc = [a * fx + b * fy + c * fz + d * mx + e * my + f * mz for a, b, c, d, e, f in self.inverse_mass]
        return (
            acc[0] + r * vc - q * wc, acc[1] + p * wc - r * uc, acc[2] + q * uc - p * vc, acc[3], acc[4], acc[5],
            r11 * u + r12 * v + r13 * w, r21 * u + r22 * v + r23 * w, r31 * u + r32 * v + r33 * w,
            p + (sphi * q + cphi * r) * sth / cth, cphi * q - sphi * r, (sphi * q + cphi * r) / cth,
        )

    def forces(self, u, v, w, p, q, r, cphi, sphi, cth, sth, n, fins):
        """(X, Y, Z, K, M, N) of [2.2]-[2.4] at the water-relative velocity (u, v, w), rates (p, q, r)."""
        (x_ur, x_uq, x_uv, x_uw, x_uu, x_uqe, x_uwe, x_uue, y_uu, z_uu, z_uqe, z_uwe, z_uue, k_upe, k_uuu, k_uu,
         m_uqe, m_uwe, m_uue, m_uu, n_uu) = fins
        cd0_r2, ct1, eps_norm = self.propeller
        m, xg, yg, zg, ixy, iyz, ixz, iy_iz, iz_ix, ix_iy, w_minus_b, moment_x, moment_y, moment_z = self.rigid
        # propeller [2.3]: eta = 0.012 n / u, Xprop = Cd0 (|eta| eta - 1), eps from Ct, Ct1
        u_adv = u if abs(u) >= MIN_ADVANCE_SPEED else math.copysign(MIN_ADVANCE_SPEED, u)
        eta = ADVANCE_GAIN * n / u_adv
        ct = ct1 * abs(eta) * eta
        sign_ratio = (1.0 if n > 0.0 else -1.0 if n < 0.0 else 0.0) * (1.0 if u_adv > 0.0 else -1.0)
        eps = -1.0 + sign_ratio * (math.sqrt(ct + 1.0 if ct > -1.0 else 0.0) - 1.0) * eps_norm
        uu, pp, qq, rr = u * u, p * p, q * q, r * r
        yc, zc, mc, nc = self._crossflow(v, w, q, r)
        x_vr, x_wq, x_vp, x_qq, x_rr, x_pq, x_pr, x_pp, x_vv, x_ww = self.surge
        x_force = (x_vr * v * r + x_wq * w * q + x_vp * v * p + x_qq * qq + x_rr * rr + x_pq * p * q + x_pr * p * r
                   + x_pp * pp + x_vv * v * v + x_ww * w * w - w_minus_b * sth
                   + x_ur * u * r + x_uq * u * q + x_uv * u * v + x_uw * u * w + x_uu * uu
                   + (x_uqe * u * q + x_uwe * u * w + x_uue * uu) * eps + cd0_r2 * uu * (abs(eta) * eta - 1.0))
        y_uv, y_vw, y_up, y_ur, y_vq, y_wp, y_wr, y_pq, y_qr = self.sway
        y_force = (y_uv * u * v + y_vw * v * w + y_up * u * p + y_ur * u * r + y_vq * v * q + y_wp * w * p
                   + y_wr * w * r + y_pq * p * q + y_qr * q * r + w_minus_b * cth * sphi
                   - m * (u * r - w * p + xg * p * q - yg * (pp + rr) + zg * q * r) + y_uu * uu + yc)
        z_uw, z_vv, z_uq, z_vp, z_vr, z_pp, z_pr, z_rr = self.heave
        z_force = (z_uw * w * u + z_vv * v * v + z_uq * u * q + z_vp * v * p + z_vr * v * r + z_pp * pp
                   + z_pr * p * r + z_rr * rr + w_minus_b * cth * cphi
                   - m * (v * p - u * q + xg * p * r + yg * q * r - zg * (pp + qq))
                   + z_uu * uu + (z_uqe * u * q + z_uwe * u * w + z_uue * uu) * eps + zc)
        k_uv, k_vw, k_up, k_ur, k_vq, k_wp, k_wr, k_pq, k_qr = self.roll
        k_moment = (k_uv * u * v + k_vw * v * w + k_up * u * p + k_ur * u * r + k_vq * v * q + k_wp * w * p
                    + k_wr * w * r + k_pq * p * q + k_qr * q * r
                    + iy_iz * q * r - ixy * p * r - (rr - qq) * iyz + ixz * p * q
                    - m * (yg * (v * p - u * q) - zg * (u * r - w * p))
                    + moment_y * cphi * cth - moment_z * cth * sphi + k_upe * u * p * eps + k_uuu * uu * u + k_uu * uu)
        m_uw, m_vv, m_uq, m_vp, m_vr, m_pp, m_pr, m_rr = self.pitch
        m_moment = (m_uw * u * w + m_vv * v * v + m_uq * u * q + m_vp * v * p + m_vr * v * r + m_pp * pp
                    + m_pr * p * r + m_rr * rr - moment_x * cphi * cth - moment_z * sth
                    + iz_ix * p * r + ixy * q * r - iyz * p * q - (pp - rr) * ixz
                    + m * (xg * (v * p - u * q) - zg * (w * q - v * r))
                    + (m_uqe * u * q + m_uwe * w * u + m_uue * uu) * eps + m_uu * uu + mc)
        n_uv, n_vw, n_up, n_ur, n_vq, n_wp, n_wr, n_pq, n_qr = self.yaw
        n_moment = (n_uv * u * v + n_vw * v * w + n_up * u * p + n_ur * u * r + n_vq * v * q + n_wp * w * p
                    + n_wr * w * r + n_pq * p * q + n_qr * q * r + moment_x * sphi * cth + moment_y * sth
                    + ix_iy * p * q + (pp - qq) * ixy + iyz * p * r - ixz * q * r
                    - m * (xg * (u * r - w * p) - yg * (w * q - v * r)) + n_uu * uu + nc)
        return x_force, y_force, z_force, k_moment, m_moment, n_moment


def current_ned(speed, direction, vertical):
    """v_c^n = [Vc cos(beta_c), Vc sin(beta_c), wc]: the water velocity in NED [2.6] (beta_c: where it flows)."""
    return speed * math.cos(direction), speed * math.sin(direction), vertical


def body_current(s, current):
    """nu_c[0:3] = R(Theta)^T v_c^n: the water velocity in BODY at the attitude of the state s [2.6]."""
    phi, theta, psi = s[9], s[10], s[11]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    vcx, vcy, vcz = current
    return (cpsi * cth * vcx + spsi * cth * vcy - sth * vcz,
            (cpsi * sth * sphi - spsi * cphi) * vcx + (cpsi * cphi + sphi * sth * spsi) * vcy + cth * sphi * vcz,
            (spsi * sphi + cpsi * cphi * sth) * vcx + (sth * spsi * cphi - cpsi * sphi) * vcy + cth * cphi * vcz)


def rk4_step(dynamics, s, held, fins, dt):
    """One classical fourth-order Runge-Kutta step of dt with the inputs held."""
    f = dynamics.derivatives
    half = 0.5 * dt
    k1 = f(s, held, fins)
    k2 = f([a + half * b for a, b in zip(s, k1)], held, fins)
    k3 = f([a + half * b for a, b in zip(s, k2)], held, fins)
    k4 = f([a + dt * b for a, b in zip(s, k3)], held, fins)
    sixth = dt / 6.0
    return [a + sixth * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]


class NpsAuvModel(Plant):
    """The 6-DOF vehicle as a plant component model (auv_cosim.plant_fmu.common.plant).

    Inputs (INPUTS, held over a communication step): the fin commands delta_r, delta_s, delta_b,
    delta_bp, delta_bs [rad], n [rad/s], Vc [m/s], beta_c [rad], wc [m/s], each finite. A fin is the
    command as is, the command clamped to +-fin_limit, or the output of a fin actuator per fin
    (auv_cosim.plant_fmu.common.fin_actuator, as AuvPlant's: lag -> rate limit -> stops at +-fin_limit; the fins
    start at 0 rad), whose exact mean angle over each substep drives that substep (second order in
    the substep, the fin angle itself exact). n is clamped to +-n_max (the 2019 file's 1500 rpm).
    Each step of h takes ceil(h / internal_step) RK4 substeps of equal length (a ratio within 1e-9 of
    an integer counts as that integer); time never enters the equations (the inputs are held), so
    none is accumulated. Outputs: the 12 states, z_up = -z, the water-relative u_r, v_r, w_r at the
    end of the step, the fin angles applied over the last step (their mean over it) and n, and per
    fin 1.0 while its deflection limit binds (|command| >= fin_limit), else 0.0.
    """

    states = STATES

    def __init__(self, dynamics, initial_state, internal_step=0.01, fin_limit=None, n_max=N_MAX, fin_dynamics=None):
        """fin_limit [rad] or None; fin_dynamics: None, or (rate_limit [rad/s], time_constant [s]) of a fin
        actuator per fin, which needs fin_limit."""
        if not (math.isfinite(internal_step) and internal_step > 0.0):
            raise ValueError(f"internal_step = {internal_step!r} must be positive and finite (0 < internal_step "
                             "< inf) [s]")
        if fin_dynamics is not None and fin_limit is None:
            raise ValueError(f"fin_dynamics = {fin_dynamics!r} needs a fin_limit: the actuator has stops")
        self.dynamics = dynamics
        self.state = [float(value) for value in initial_state]
        self.internal_step = internal_step  # s, RK4 step bound
        self.fin_limit = fin_limit  # rad, or None
        self.n_max = n_max  # rad/s
        self.actuators = None if fin_dynamics is None else [FinActuator(fin_limit, *fin_dynamics) for _ in FINS]
        self.commands = [0.0] * 5  # rad, the fin commands held over the last step
        self.applied = [0.0] * 9  # the inputs as applied over the last step: fin angles (mean), n, current

    def _held(self, inputs):
        """Check the inputs, store the commands; (commands as the fins take them, n clamped, the current)."""
        if not math.isfinite(sum(inputs)):  # before cos(beta_c): name the input, not a math domain error
            require_finite("input", INPUTS, inputs, INPUTS_MUST_BE_FINITE)
        self.commands = list(inputs[:5])
        limit, n_max, n = self.fin_limit, self.n_max, inputs[5]
        fins = self.commands if limit is None or self.actuators is not None else [
            limit if d > limit else -limit if d < -limit else d for d in self.commands]
        n = n_max if n > n_max else -n_max if n < -n_max else n
        return fins, n, inputs[6:]

    def _outputs(self):
        s, limit = self.state, self.fin_limit
        uc, vc, wc = body_current(s, current_ned(*self.applied[6:]))
        saturated = [0.0] * 5 if limit is None else [1.0 if abs(c) >= limit else 0.0 for c in self.commands]
        return (*s, 0.0 - s[8], s[0] - uc, s[1] - vc, s[2] - wc, *self.applied[:6], *saturated)  # 0 - z: no -0.0

    def start(self, t0, inputs):
        fins, n, current = self._held(inputs)
        if self.actuators is not None:
            fins = [actuator.angle for actuator in self.actuators]
        self.applied = [*fins, n, *current]
        return self._outputs()

    def substeps(self, h):
        """The number of RK4 substeps for a communication step h; ValueError beyond MAX_SUBSTEPS."""
        ratio = h / self.internal_step
        if not ratio <= MAX_SUBSTEPS:
            raise ValueError(f"h = {h!r} needs {ratio:.3g} RK4 substeps of internal_step = {self.internal_step!r} s: "
                             f"at most {MAX_SUBSTEPS} per communication step (take shorter steps or a longer "
                             "internal_step)")
        return max(1, math.ceil(ratio - 1e-9))

    def step(self, t, h, inputs):
        fins, n, current = self._held(inputs)
        count = self.substeps(h)
        dt = h / count
        held = (*fins, n, *current_ned(*current))
        try:
            if self.actuators is None:
                self.state = self._integrate(self.state, held, self.dynamics.fin_terms(*fins), dt, count)
            else:
                fins = self._integrate_with_actuators(held, dt, count)
        except (ArithmeticError, ValueError) as error:  # overflow, or sin/cos of an infinite angle
            raise ValueError(f"the state is no longer finite within the step ({type(error).__name__}: {error}): "
                             "floating-point overflow (state, inputs or parameters too large)") from None
        self.applied = [*fins, n, *current]
        return self._outputs()

    def _integrate(self, s, held, fin_terms, dt, count):
        for _ in range(count):
            s = rk4_step(self.dynamics, s, held, fin_terms, dt)
        return s

    def _integrate_with_actuators(self, held, dt, count):
        """Each substep driven by the actuators' mean angles over it; the mean angles over the whole step."""
        total = [0.0] * 5
        s, rest = self.state, held[5:]
        for _ in range(count):
            means = [actuator.step(command, dt) for actuator, command in zip(self.actuators, self.commands)]
            s = rk4_step(self.dynamics, s, (*means, *rest), self.dynamics.fin_terms(*means), dt)
            total = [a + b for a, b in zip(total, means)]
        self.state = s
        return [value / count for value in total]

    def save(self):
        angles = None if self.actuators is None else [actuator.save() for actuator in self.actuators]
        return {"state": list(self.state), "commands": list(self.commands), "applied": list(self.applied),
                "fins": angles}

    def restore(self, state):
        self.state = [float(v) for v in state["state"]]
        self.commands = [float(v) for v in state["commands"]]
        self.applied = [float(v) for v in state["applied"]]
        if self.actuators is not None:
            for actuator, angle in zip(self.actuators, state["fins"]):
                actuator.restore(angle)
