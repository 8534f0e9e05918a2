/*
 * NpsAuv: the nonlinear 6-DOF NPS AUV II (Healey & Lienard 1993) with the ocean current as moving water,
 * plant_fmu/npsauv/model.py and fmu.py in C, operation for operation (sections of the design note
 * docs/design/nonlinear-npsauv.md in brackets). Ported from MSS VESSELS/npsauv.m of 2019-08-01 (MIT
 * License, Copyright (c) 2004, 2023 Thor I. Fossen; npsauv.m by T. Lauvdal (1994), revised by
 * T. I. Fossen, G. Antonelli, A. Sundaresan and D. Hansch), through the Python port; see model.py for
 * the licence text, the variants ("corrected", "mss2019") and the fixes.
 *
 * State s = [u v w p q r | x y z | phi theta psi] (NED, zyx Euler angles) [1]:
 *     M d/dt nu_r = tau(nu_r, Theta, fins, n)                     [2.1]-[2.4]
 *     d/dt nu = d/dt nu_r - omega x nu_c,  nu_c = R(Theta)^T v_c^n [2.6]
 *     d/dt p_n = R(Theta) nu[0:3],  d/dt Theta = T(Theta) nu[3:6]  [2.5]
 * integrated by fixed-step RK4, ceil(h / internal_step) equal substeps per communication step.
 * Inputs delta_r delta_s delta_b delta_bp delta_bs n Vc beta_c wc; outputs the 12 states, z_up, u_r, v_r,
 * w_r, the applied fins and n, the fins' saturation flags.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fin_actuator.h"
#include "fmu_variables.h"
#include "python_random.h"

#include "npsauv_data.h" /* the derivatives, M^-1 and vehicle of model.py (generated) */

#define FIN_TERMS 21

typedef struct {
    int mss2019;
    double c[COEFFICIENTS];
    double inverse_mass[6][6];
    double r2, r3, r4;
    double propeller[3], rigid[14], surge[10], sway[9], heave[8], roll[9], pitch[8], yaw[9];
    double stations[DRAG_STRIPS];
    int station_count;
    double drag_weight, drag_cy, drag_cz;
} Dynamics;

typedef struct {
    Dynamics dynamics;
    double state[12];
    double internal_step, fin_limit, n_max;
    int limited, actuated;
    FinActuator actuators[FIN_COUNT];
    double commands[FIN_COUNT]; /* rad, held over the last step */
    double applied[9];          /* fin angles (mean), n, Vc, beta_c, wc as applied over the last step */
} NpsAuv;

const size_t model_state_size = sizeof(NpsAuv);

/* -- the mass matrix [2.1] ----------------------------------------------------------------------------- */
static void prime_scales(double rho, double r[4])
{
    double half = 0.5 * rho;
    for (int k = 2; k <= 5; k++)
        r[k - 2] = half * pow(LENGTH, (double)k);
}

static void mass_matrix(const double *c, double rho, double m6[6][6])
{
    double r[4];
    prime_scales(rho, r);
    double r3 = r[1], r4 = r[2], r5 = r[3];
    double m = MASS, xg = CG[0], yg = CG[1], zg = CG[2];
    double ix = INERTIA[0], iy = INERTIA[1], iz = INERTIA[2];
    double ixy = PRODUCTS_OF_INERTIA[0], iyz = PRODUCTS_OF_INERTIA[1], ixz = PRODUCTS_OF_INERTIA[2];
    const double rigid[6][6] = {
        {m, 0.0, 0.0, 0.0, m * zg, -m * yg},
        {0.0, m, 0.0, -m * zg, 0.0, m * xg},
        {0.0, 0.0, m, m * yg, -m * xg, 0.0},
        {0.0, -m * zg, m * yg, ix, -ixy, -ixz},
        {m * zg, 0.0, -m * xg, -ixy, iy, -iyz},
        {-m * yg, m * xg, 0.0, -ixz, -iyz, iz},
    };
    const double added[6][6] = {
        {-r3 * c[C_Xudot], 0.0, 0.0, 0.0, 0.0, 0.0},
        {0.0, -r3 * c[C_Yvdot], 0.0, -r4 * c[C_Ypdot], 0.0, -r4 * c[C_Yrdot]},
        {0.0, 0.0, -r3 * c[C_Zwdot], 0.0, -r4 * c[C_Zqdot], 0.0},
        {0.0, -r4 * c[C_Kvdot], 0.0, -r5 * c[C_Kpdot], 0.0, -r5 * c[C_Krdot]},
        {0.0, 0.0, -r4 * c[C_Mwdot], 0.0, -r5 * c[C_Mqdot], 0.0},
        {0.0, -r4 * c[C_Nvdot], 0.0, -r5 * c[C_Npdot], 0.0, -r5 * c[C_Nrdot]},
    };
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++)
            m6[i][j] = rigid[i][j] + added[i][j];
}

/* Cholesky of the symmetric part: 1 with the message unless every pivot is positive and finite. */
static int check_positive_definite(double matrix[6][6], Message *message)
{
    double sym[6][6], lower[6][6] = {{0.0}};
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++)
            sym[i][j] = 0.5 * (matrix[i][j] + matrix[j][i]);
    for (int j = 0; j < 6; j++) {
        double sum = 0.0;
        for (int k = 0; k < j; k++)
            sum += lower[j][k] * lower[j][k];
        double pivot = sym[j][j] - sum;
        if (!(pivot > 0.0 && isfinite(pivot))) {
            char shown[40];
            format_real(shown, sizeof shown, pivot);
            return fail(message, "the mass matrix M = M_RB + M_A is not positive definite (pivot %d = %s): the "
                        "added-mass derivatives (...dot) or rho give a non-positive kinetic energy", j + 1, shown);
        }
        lower[j][j] = sqrt(pivot);
        for (int i = j + 1; i < 6; i++) {
            double s = 0.0;
            for (int k = 0; k < j; k++)
                s += lower[i][k] * lower[j][k];
            lower[i][j] = (sym[i][j] - s) / lower[j][j];
        }
    }
    return 0;
}

/* Gauss-Jordan elimination with partial pivoting (npsauv.inverse). */
static void inverse(double matrix[6][6], double result[6][6])
{
    double rows[6][12];
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 12; j++)
            rows[i][j] = j < 6 ? matrix[i][j] : (i == j - 6 ? 1.0 : 0.0);
    for (int col = 0; col < 6; col++) {
        int pivot = col;
        for (int i = col + 1; i < 6; i++) /* Python's max(..., key=abs): the first of the largest */
            if (fabs(rows[i][col]) > fabs(rows[pivot][col]))
                pivot = i;
        double swap[12];
        memcpy(swap, rows[col], sizeof swap);
        memcpy(rows[col], rows[pivot], sizeof swap);
        memcpy(rows[pivot], swap, sizeof swap);
        double scale = rows[col][col];
        for (int j = 0; j < 12; j++)
            rows[col][j] = rows[col][j] / scale;
        for (int i = 0; i < 6; i++)
            if (i != col && rows[i][col] != 0.0) {
                double factor = rows[i][col];
                for (int j = 0; j < 12; j++)
                    rows[i][j] = rows[i][j] - factor * rows[col][j];
            }
    }
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++)
            result[i][j] = rows[i][6 + j];
}

static int mss2019_mass_check(const double *c, double rho, Message *message)
{
    double file_matrix[6][6], matrix[6][6];
    mass_matrix(PRIMED, RHO_FILE, file_matrix);
    mass_matrix(c, rho, matrix);
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++)
            if (fabs(matrix[i][j] - file_matrix[i][j]) > 1e-12 * fabs(file_matrix[i][j]))
                return fail(message, "variant = 'mss2019' multiplies by the 2019 file's rounded M^-1, the inverse of "
                            "the file's mass matrix only; here M[%c][%c] = %.6g instead of %.6g (rho, uncertainty or "
                            "an added-mass derivative changed): use variant = 'corrected'", "XYZKMN"[i], "uvwpqr"[j],
                            matrix[i][j], file_matrix[i][j]);
    return 0;
}

/* -- the force constants [2.2], [2.3] and the drag stations [2.4] ------------------------------------ */
static void constants(Dynamics *d, double rho, double cd0)
{
    const double *c = d->c;
    double r[4];
    prime_scales(rho, r);
    double r2 = r[0], r3 = r[1], r4 = r[2], r5 = r[3];
    double m = MASS, xg = CG[0], yg = CG[1], zg = CG[2], xb = CB[0], yb = CB[1], zb = CB[2];
    double mp = m / r3;
    double ix = INERTIA[0], iy = INERTIA[1], iz = INERTIA[2];
    d->r2 = r2, d->r3 = r3, d->r4 = r4;
    double ct_gain = THRUST_GAIN * LENGTH * LENGTH / 2.0;
    const double propeller[3] = {r2 * cd0, ct_gain, 1.0 / (sqrt(ct_gain + 1.0) - 1.0)};
    const double rigid[14] = {m, xg, yg, zg, PRODUCTS_OF_INERTIA[0], PRODUCTS_OF_INERTIA[1], PRODUCTS_OF_INERTIA[2],
                              iy - iz, iz - ix, ix - iy, WEIGHT - BUOYANCY, xg * WEIGHT - xb * BUOYANCY,
                              yg * WEIGHT - yb * BUOYANCY, zg * WEIGHT - zb * BUOYANCY};
    const double surge[10] = {r3 * (mp + c[C_Xvr]), r3 * (c[C_Xwq] - mp), r3 * c[C_Xvp],
                              r4 * (mp * xg / LENGTH + c[C_Xqq]), r4 * (mp * xg / LENGTH + c[C_Xrr]),
                              -r4 * mp * yg / LENGTH, r4 * (c[C_Xpr] - mp * zg / LENGTH), r4 * c[C_Xpp],
                              r2 * c[C_Xvv], r2 * c[C_Xww]};
    const double sway[9] = {r2 * c[C_Yv], r2 * c[C_Yvw], r3 * c[C_Yp], r3 * c[C_Yr], r3 * c[C_Yvq], r3 * c[C_Ywp],
                            r3 * c[C_Ywr], r4 * c[C_Ypq], r4 * c[C_Yqr]};
    const double heave[8] = {r2 * c[C_Zw], r2 * c[C_Zvv], r3 * c[C_Zq], r3 * c[C_Zvp], r3 * c[C_Zvr], r4 * c[C_Zpp],
                             r4 * c[C_Zpr], r4 * c[C_Zrr]};
    const double roll[9] = {r3 * c[C_Kv], r3 * c[C_Kvw], r4 * c[C_Kp], r4 * c[C_Kr], r4 * c[C_Kvq], r4 * c[C_Kwp],
                            r4 * c[C_Kwr], r5 * c[C_Kpq], r5 * c[C_Kqr]};
    const double pitch[8] = {r3 * c[C_Muw], r3 * c[C_Mvv], r4 * c[C_Muq], r4 * c[C_Mvp], r4 * c[C_Mvr], r5 * c[C_Mpp],
                             r5 * c[C_Mpr], r5 * c[C_Mrr]};
    const double yaw[9] = {r3 * c[C_Nv], r3 * c[C_Nvw], r4 * c[C_Np], r4 * c[C_Nr], r4 * c[C_Nvq], r4 * c[C_Nwp],
                           r4 * c[C_Nwr], r5 * c[C_Npq], r5 * c[C_Nqr]};
    memcpy(d->propeller, propeller, sizeof propeller);
    memcpy(d->rigid, rigid, sizeof rigid);
    memcpy(d->surge, surge, sizeof surge);
    memcpy(d->sway, sway, sizeof sway);
    memcpy(d->heave, heave, sizeof heave);
    memcpy(d->roll, roll, sizeof roll);
    memcpy(d->pitch, pitch, sizeof pitch);
    memcpy(d->yaw, yaw, sizeof yaw);
}

static void drag_stations(Dynamics *d, double rho, const double drag[4])
{
    if (d->mss2019) {
        double step = LENGTH / 10.0;
        d->station_count = MSS2019_STATIONS;
        for (int k = 0; k < MSS2019_STATIONS; k++)
            d->stations[k] = -LENGTH / 2.0 + (double)k * step;
        d->drag_weight = 0.5 * rho * step;
        d->drag_cy = MSS2019_WEIGHTS[0], d->drag_cz = MSS2019_WEIGHTS[1];
    } else {
        double step = LENGTH / DRAG_STRIPS;
        d->station_count = DRAG_STRIPS;
        for (int k = 0; k < DRAG_STRIPS; k++)
            d->stations[k] = -LENGTH / 2.0 + ((double)k + 0.5) * step;
        d->drag_weight = 0.5 * rho * step;
        d->drag_cy = drag[0] * drag[2], d->drag_cz = drag[1] * drag[3];
    }
}

static int all_finite(const double *values, int count)
{
    for (int i = 0; i < count; i++)
        if (!isfinite(values[i]))
            return 0;
    return 1;
}

static int dynamics_init(Dynamics *d, double rho, int mss2019, const double drag[4], double cd0, Message *message)
{
    char shown[40];
    double matrix[6][6];
    d->mss2019 = mss2019;
    mass_matrix(d->c, rho, matrix);
    format_real(shown, sizeof shown, rho);
    if (!all_finite(&matrix[0][0], 36))
        return fail(message, "rho = %s: the mass matrix overflows floating point", shown);
    if (check_positive_definite(matrix, message))
        return 1;
    if (mss2019) {
        if (mss2019_mass_check(d->c, rho, message))
            return 1;
        memcpy(d->inverse_mass, MSS2019_INVERSE, sizeof d->inverse_mass);
    } else
        inverse(matrix, d->inverse_mass);
    constants(d, rho, cd0);
    drag_stations(d, rho, drag);
    const double drag_constants[3] = {d->drag_weight, d->drag_cy, d->drag_cz};
    if (!(all_finite(d->propeller, 3) && all_finite(d->rigid, 14) && all_finite(d->surge, 10)
          && all_finite(d->sway, 9) && all_finite(d->heave, 8) && all_finite(d->roll, 9) && all_finite(d->pitch, 8)
          && all_finite(d->yaw, 9) && all_finite(drag_constants, 3) && all_finite(&d->inverse_mass[0][0], 36)))
        return fail(message, "rho = %s with these coefficients: a force coefficient overflows floating point", shown);
    return 0;
}

/* The constants of tau1..tau6 [2.3] for the fins held over a (sub)step (npsauv.NpsAuvDynamics.fin_terms). */
static void fin_terms(const Dynamics *d, const double fins[FIN_COUNT], double out[FIN_TERMS])
{
    const double *c = d->c;
    double r2 = d->r2, r3 = d->r3, r4 = d->r4;
    double delta_r = fins[0], delta_s = fins[1], delta_b = fins[2];
    double bow = fins[3] + fins[4];
    const double terms[FIN_TERMS] = {
        r3 * c[C_Xrdr] * delta_r, r3 * (c[C_Xqds] * delta_s + c[C_Xqdb2] * bow), r2 * c[C_Xvdr] * delta_r,
        r2 * (c[C_Xwds] * delta_s + c[C_Xwdb2] * bow),
        r2 * (c[C_Xdsds] * delta_s * delta_s + c[C_Xdbdb2] * delta_b * delta_b + c[C_Xdrdr] * delta_r * delta_r),
        r3 * c[C_Xqdsn] * delta_s, r2 * c[C_Xwdsn] * delta_s, r2 * c[C_Xdsdsn] * delta_s * delta_s,
        r2 * c[C_Ydr] * delta_r,
        r2 * (c[C_Zds] * delta_s + c[C_Zdb2] * bow), r3 * c[C_Zqn], r2 * c[C_Zwn], r2 * c[C_Zdsn] * delta_s,
        r4 * c[C_Kpn], r3 * c[C_Kprop], r3 * c[C_Kdb2] * bow,
        r4 * c[C_Mqn], r3 * c[C_Mwn], r3 * c[C_Mdsn] * delta_s, r3 * (c[C_Mds] * delta_s + c[C_Mdb2] * bow),
        r3 * (c[C_Nprop] + c[C_Ndr] * delta_r),
    };
    memcpy(out, terms, sizeof terms);
}

/* -- cross-flow drag [2.4]: (Y_cf, Z_cf, M_cf, N_cf) ----------------------------------------------------- */
static void crossflow_corrected(const Dynamics *d, double v, double w, double q, double r, double out[4])
{
    double cy = d->drag_cy, cz = d->drag_cz, fy = 0.0, fz = 0.0, my = 0.0, nz = 0.0;
    for (int k = 0; k < d->station_count; k++) {
        double x = d->stations[k];
        double vl = v + x * r, wl = w - x * q;
        double square = vl * vl + wl * wl;
        if (square > MIN_CROSS_FLOW_SQUARED) {
            double f = (cy * vl * vl + cz * wl * wl) / sqrt(square);
            double sway = f * vl, heave = f * wl;
            fy += sway;
            fz += heave;
            my += heave * x;
            nz += sway * x;
        }
    }
    double k = d->drag_weight;
    out[0] = -k * fy, out[1] = -k * fz, out[2] = k * my, out[3] = -k * nz;
}

static void crossflow_mss2019(const Dynamics *d, double v, double w, double q, double r, double out[4])
{
    out[0] = out[1] = out[2] = out[3] = 0.0;
    if (v * v + w * w == 0.0) /* the file's "if ~(Ucf == 0)" at xL = 0 */
        return;
    double cy = d->drag_cy, cz = d->drag_cz, fy = 0.0, fz = 0.0, my = 0.0, nz = 0.0;
    for (int k = 0; k < d->station_count; k++) {
        double x = d->stations[k];
        double vl = v + x * r, wl = w - x * q;
        double square = vl * vl + wl * wl;
        if (square > 0.0) {
            double f = (cy * vl * vl + cz * wl * wl) / sqrt(square);
            fy += f * vl;
            fz += f * wl;
            my += f * (w + x * q) * x;
            nz += f * vl * x;
        }
    }
    double k = d->drag_weight;
    out[0] = -k * fy, out[1] = k * fz, out[2] = -k * my, out[3] = -k * nz;
}

/* -- the right-hand side [2], [2.5], [2.6] -------------------------------------------------------------- */
static void forces(const Dynamics *d, double u, double v, double w, double p, double q, double r, double cphi,
                   double sphi, double cth, double sth, double n, const double fins[FIN_TERMS], double out[6])
{
    double x_ur = fins[0], x_uq = fins[1], x_uv = fins[2], x_uw = fins[3], x_uu = fins[4], x_uqe = fins[5];
    double x_uwe = fins[6], x_uue = fins[7], y_uu = fins[8], z_uu = fins[9], z_uqe = fins[10], z_uwe = fins[11];
    double z_uue = fins[12], k_upe = fins[13], k_uuu = fins[14], k_uu = fins[15], m_uqe = fins[16];
    double m_uwe = fins[17], m_uue = fins[18], m_uu = fins[19], n_uu = fins[20];
    double cd0_r2 = d->propeller[0], ct1 = d->propeller[1], eps_norm = d->propeller[2];
    const double *g = d->rigid;
    double m = g[0], xg = g[1], yg = g[2], zg = g[3], ixy = g[4], iyz = g[5], ixz = g[6], iy_iz = g[7];
    double iz_ix = g[8], ix_iy = g[9], w_minus_b = g[10], moment_x = g[11], moment_y = g[12], moment_z = g[13];
    double u_adv = fabs(u) >= MIN_ADVANCE_SPEED ? u : copysign(MIN_ADVANCE_SPEED, u);
    double eta = ADVANCE_GAIN * n / u_adv;
    double ct = ct1 * fabs(eta) * eta;
    double sign_ratio = (n > 0.0 ? 1.0 : n < 0.0 ? -1.0 : 0.0) * (u_adv > 0.0 ? 1.0 : -1.0);
    double eps = -1.0 + sign_ratio * (sqrt(ct > -1.0 ? ct + 1.0 : 0.0) - 1.0) * eps_norm;
    double uu = u * u, pp = p * p, qq = q * q, rr = r * r, cf[4];
    if (d->mss2019)
        crossflow_mss2019(d, v, w, q, r, cf);
    else
        crossflow_corrected(d, v, w, q, r, cf);
    double yc = cf[0], zc = cf[1], mc = cf[2], nc = cf[3];
    const double *s = d->surge;
    out[0] = (s[0] * v * r + s[1] * w * q + s[2] * v * p + s[3] * qq + s[4] * rr + s[5] * p * q + s[6] * p * r
              + s[7] * pp + s[8] * v * v + s[9] * w * w - w_minus_b * sth
              + x_ur * u * r + x_uq * u * q + x_uv * u * v + x_uw * u * w + x_uu * uu
              + (x_uqe * u * q + x_uwe * u * w + x_uue * uu) * eps + cd0_r2 * uu * (fabs(eta) * eta - 1.0));
    const double *y = d->sway;
    out[1] = (y[0] * u * v + y[1] * v * w + y[2] * u * p + y[3] * u * r + y[4] * v * q + y[5] * w * p
              + y[6] * w * r + y[7] * p * q + y[8] * q * r + w_minus_b * cth * sphi
              - m * (u * r - w * p + xg * p * q - yg * (pp + rr) + zg * q * r) + y_uu * uu + yc);
    const double *z = d->heave;
    out[2] = (z[0] * w * u + z[1] * v * v + z[2] * u * q + z[3] * v * p + z[4] * v * r + z[5] * pp
              + z[6] * p * r + z[7] * rr + w_minus_b * cth * cphi
              - m * (v * p - u * q + xg * p * r + yg * q * r - zg * (pp + qq))
              + z_uu * uu + (z_uqe * u * q + z_uwe * u * w + z_uue * uu) * eps + zc);
    const double *k = d->roll;
    out[3] = (k[0] * u * v + k[1] * v * w + k[2] * u * p + k[3] * u * r + k[4] * v * q + k[5] * w * p
              + k[6] * w * r + k[7] * p * q + k[8] * q * r
              + iy_iz * q * r - ixy * p * r - (rr - qq) * iyz + ixz * p * q
              - m * (yg * (v * p - u * q) - zg * (u * r - w * p))
              + moment_y * cphi * cth - moment_z * cth * sphi + k_upe * u * p * eps + k_uuu * uu * u + k_uu * uu);
    const double *mm = d->pitch;
    out[4] = (mm[0] * u * w + mm[1] * v * v + mm[2] * u * q + mm[3] * v * p + mm[4] * v * r + mm[5] * pp
              + mm[6] * p * r + mm[7] * rr - moment_x * cphi * cth - moment_z * sth
              + iz_ix * p * r + ixy * q * r - iyz * p * q - (pp - rr) * ixz
              + m * (xg * (v * p - u * q) - zg * (w * q - v * r))
              + (m_uqe * u * q + m_uwe * w * u + m_uue * uu) * eps + m_uu * uu + mc);
    const double *nn = d->yaw;
    out[5] = (nn[0] * u * v + nn[1] * v * w + nn[2] * u * p + nn[3] * u * r + nn[4] * v * q + nn[5] * w * p
              + nn[6] * w * r + nn[7] * p * q + nn[8] * q * r + moment_x * sphi * cth + moment_y * sth
              + ix_iy * p * q + (pp - qq) * ixy + iyz * p * r - ixz * q * r
              - m * (xg * (u * r - w * p) - yg * (w * q - v * r)) + n_uu * uu + nc);
}

/* held: n, then the water velocity in NED (vcx, vcy, vcz). */
static void derivatives(const Dynamics *d, const double s[12], const double held[4], const double fins[FIN_TERMS],
                        double out[12])
{
    double u = s[0], v = s[1], w = s[2], p = s[3], q = s[4], r = s[5], phi = s[9], theta = s[10], psi = s[11];
    double n = held[0], vcx = held[1], vcy = held[2], vcz = held[3];
    double cphi = cos(phi), sphi = sin(phi), cth = cos(theta), sth = sin(theta), cpsi = cos(psi), spsi = sin(psi);
    double r11 = cpsi * cth, r12 = cpsi * sth * sphi - spsi * cphi, r13 = spsi * sphi + cpsi * cphi * sth;
    double r21 = spsi * cth, r22 = cpsi * cphi + sphi * sth * spsi, r23 = sth * spsi * cphi - cpsi * sphi;
    double r31 = -sth, r32 = cth * sphi, r33 = cth * cphi;
    double uc = r11 * vcx + r21 * vcy + r31 * vcz;
    double vc = r12 * vcx + r22 * vcy + r32 * vcz;
    double wc = r13 * vcx + r23 * vcy + r33 * vcz;
    double f[6], acc[6];
    forces(d, u - uc, v - vc, w - wc, p, q, r, cphi, sphi, cth, sth, n, fins, f);
    for (int i = 0; i < 6; i++) {
        const double *a = d->inverse_mass[i];
        acc[i] = a[0] * f[0] + a[1] * f[1] + a[2] * f[2] + a[3] * f[3] + a[4] * f[4] + a[5] * f[5];
    }
    const double result[12] = {
        acc[0] + r * vc - q * wc, acc[1] + p * wc - r * uc, acc[2] + q * uc - p * vc, acc[3], acc[4], acc[5],
        r11 * u + r12 * v + r13 * w, r21 * u + r22 * v + r23 * w, r31 * u + r32 * v + r33 * w,
        p + (sphi * q + cphi * r) * sth / cth, cphi * q - sphi * r, (sphi * q + cphi * r) / cth,
    };
    memcpy(out, result, sizeof result);
}

static void rk4_step(const Dynamics *d, double s[12], const double held[4], const double fins[FIN_TERMS], double dt)
{
    double k1[12], k2[12], k3[12], k4[12], x[12];
    double half = 0.5 * dt;
    derivatives(d, s, held, fins, k1);
    for (int i = 0; i < 12; i++)
        x[i] = s[i] + half * k1[i];
    derivatives(d, x, held, fins, k2);
    for (int i = 0; i < 12; i++)
        x[i] = s[i] + half * k2[i];
    derivatives(d, x, held, fins, k3);
    for (int i = 0; i < 12; i++)
        x[i] = s[i] + dt * k3[i];
    derivatives(d, x, held, fins, k4);
    double sixth = dt / 6.0;
    for (int i = 0; i < 12; i++)
        s[i] = s[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
}

/* -- the plant model ------------------------------------------------------------------------------------ */
static void uncertainty_factors(double p, unsigned seed, double factors[COEFFICIENTS])
{
    PythonRandom random;
    if (seed > 0)
        python_random_seed(&random, seed);
    for (int i = 0; i < COEFFICIENTS; i++)
        factors[i] = seed == 0 ? 1.0 + p : 1.0 + p * (-1.0 + 2.0 * python_random_random(&random));
}

int model_build(void *state, const Values *p, Message *message)
{
    NpsAuv *model = state;
    Dynamics *d = &model->dynamics;
    double factors[COEFFICIENTS];
    uncertainty_factors(real_value(p, VR_uncertainty), (unsigned)integer_value(p, VR_uncertainty_seed), factors);
    for (int i = 0; i < COEFFICIENTS; i++)
        d->c[i] = real_value(p, COEFFICIENT_VR[i]) * factors[i];
    const double drag[4] = {real_value(p, VR_Cdy), real_value(p, VR_Cdz), real_value(p, VR_Hx), real_value(p, VR_Bx)};
    if (dynamics_init(d, real_value(p, VR_rho), strcmp(string_value(p, VR_variant), "mss2019") == 0, drag,
                      real_value(p, VR_Cd0), message))
        return 1;
    const fmi2ValueReference initial[12] = {VR_u_0, VR_v_0, VR_w_0, VR_p_0, VR_q_0, VR_r_0,
                                            VR_x_0, VR_y_0, VR_z_0, VR_phi_0, VR_theta_0, VR_psi_0};
    for (int i = 0; i < 12; i++)
        model->state[i] = real_value(p, initial[i]);
    model->internal_step = real_value(p, VR_internal_step);
    if (!(isfinite(model->internal_step) && model->internal_step > 0.0)) {
        char shown[40];
        format_real(shown, sizeof shown, model->internal_step);
        return fail(message, "internal_step = %s must be positive and finite (0 < internal_step < inf) [s]", shown);
    }
    model->actuated = boolean_value(p, VR_fin_actuator);
    model->limited = boolean_value(p, VR_fin_saturation) || model->actuated;
    model->fin_limit = real_value(p, VR_fin_limit);
    model->n_max = real_value(p, VR_n_max);
    for (int i = 0; model->actuated && i < FIN_COUNT; i++)
        if (fin_actuator_init(&model->actuators[i], model->fin_limit, real_value(p, VR_fin_rate_limit),
                              real_value(p, VR_fin_time_constant), message))
            return 1;
    memset(model->commands, 0, sizeof model->commands);
    memset(model->applied, 0, sizeof model->applied);
    return 0;
}

/* The commands stored; the fins as the plant takes them (clamped unless an actuator has them) and n clamped. */
static double held_inputs(NpsAuv *model, const double *inputs, double fins[FIN_COUNT])
{
    double limit = model->fin_limit, n_max = model->n_max, n = inputs[5];
    for (int i = 0; i < FIN_COUNT; i++) {
        double command = model->commands[i] = inputs[i];
        fins[i] = !model->limited || model->actuated ? command
                  : command > limit ? limit : command < -limit ? -limit : command;
    }
    return n > n_max ? n_max : n < -n_max ? -n_max : n;
}

static void current_ned(double speed, double direction, double vertical, double out[3])
{
    out[0] = speed * cos(direction), out[1] = speed * sin(direction), out[2] = vertical;
}

static void write_outputs(const NpsAuv *model, double *outputs)
{
    const double *s = model->state;
    double current[3];
    current_ned(model->applied[6], model->applied[7], model->applied[8], current);
    double cphi = cos(s[9]), sphi = sin(s[9]), cth = cos(s[10]), sth = sin(s[10]), cpsi = cos(s[11]),
           spsi = sin(s[11]);
    double vcx = current[0], vcy = current[1], vcz = current[2];
    double uc = cpsi * cth * vcx + spsi * cth * vcy - sth * vcz;
    double vc = (cpsi * sth * sphi - spsi * cphi) * vcx + (cpsi * cphi + sphi * sth * spsi) * vcy + cth * sphi * vcz;
    double wc = (spsi * sphi + cpsi * cphi * sth) * vcx + (sth * spsi * cphi - cpsi * sphi) * vcy + cth * cphi * vcz;
    memcpy(outputs, s, 12 * sizeof(double));
    outputs[12] = 0.0 - s[8];
    outputs[13] = s[0] - uc, outputs[14] = s[1] - vc, outputs[15] = s[2] - wc;
    memcpy(outputs + 16, model->applied, 6 * sizeof(double));
    for (int i = 0; i < FIN_COUNT; i++)
        outputs[22 + i] = model->limited && fabs(model->commands[i]) >= model->fin_limit ? 1.0 : 0.0;
}

static void set_applied(NpsAuv *model, const double fins[FIN_COUNT], double n, const double *inputs)
{
    memcpy(model->applied, fins, FIN_COUNT * sizeof(double));
    model->applied[5] = n;
    model->applied[6] = inputs[6], model->applied[7] = inputs[7], model->applied[8] = inputs[8];
}

int model_start(void *state, double t0, const double *inputs, double *outputs, Message *message)
{
    (void)t0;
    (void)message;
    NpsAuv *model = state;
    double fins[FIN_COUNT];
    double n = held_inputs(model, inputs, fins);
    for (int i = 0; model->actuated && i < FIN_COUNT; i++)
        fins[i] = model->actuators[i].angle;
    set_applied(model, fins, n, inputs);
    write_outputs(model, outputs);
    return 0;
}

/* ceil(h / internal_step) substeps (a ratio within 1e-9 of an integer counts as it), at most MAX_SUBSTEPS. */
static int substeps(const NpsAuv *model, double h, double *count, Message *message)
{
    double ratio = h / model->internal_step;
    if (!(ratio <= MAX_SUBSTEPS)) {
        char shown_h[40], shown_step[40];
        format_real(shown_h, sizeof shown_h, h);
        format_real(shown_step, sizeof shown_step, model->internal_step);
        return fail(message, "h = %s needs %.3g RK4 substeps of internal_step = %s s: at most %d per communication "
                    "step (take shorter steps or a longer internal_step)", shown_h, ratio, shown_step,
                    (int)MAX_SUBSTEPS);
    }
    double substeps = ceil(ratio - 1e-9);
    *count = substeps > 1.0 ? substeps : 1.0;
    return 0;
}

int model_step(void *state, double t, double h, const double *inputs, double *outputs, Message *message)
{
    (void)t;
    NpsAuv *model = state;
    double fins[FIN_COUNT], count = 1.0, terms[FIN_TERMS], held[4];
    double n = held_inputs(model, inputs, fins);
    if (substeps(model, h, &count, message))
        return 1;
    double dt = h / count;
    int substep_count = (int)count; /* 1 to MAX_SUBSTEPS */
    held[0] = n;
    current_ned(inputs[6], inputs[7], inputs[8], held + 1);
    if (!model->actuated) {
        fin_terms(&model->dynamics, fins, terms);
        for (int k = 0; k < substep_count; k++)
            rk4_step(&model->dynamics, model->state, held, terms, dt);
    } else {
        double total[FIN_COUNT] = {0.0}, means[FIN_COUNT];
        for (int k = 0; k < substep_count; k++) {
            for (int i = 0; i < FIN_COUNT; i++)
                means[i] = fin_actuator_step(&model->actuators[i], model->commands[i], dt);
            fin_terms(&model->dynamics, means, terms);
            rk4_step(&model->dynamics, model->state, held, terms, dt);
            for (int i = 0; i < FIN_COUNT; i++)
                total[i] = total[i] + means[i];
        }
        for (int i = 0; i < FIN_COUNT; i++)
            fins[i] = total[i] / count;
    }
    set_applied(model, fins, n, inputs);
    write_outputs(model, outputs);
    return 0;
}

int model_check_state(const void *state_bytes, const void *built_bytes, const Values *values, double time,
                      Message *message)
{
    (void)time;
    const NpsAuv *state = state_bytes, *built = built_bytes;
    const fmi2ValueReference outputs[12] = {VR_u, VR_v, VR_w, VR_p, VR_q, VR_r,
                                            VR_x, VR_y, VR_z, VR_phi, VR_theta, VR_psi};
    char name[200];
    if (SAME(dynamics) || SAME(internal_step) || SAME(fin_limit) || SAME(n_max) || SAME(limited) || SAME(actuated)
        || check_finite_fields(state->state, 12, "state", message)
        || check_finite_fields(state->commands, FIN_COUNT, "commands", message)
        || check_finite_fields(state->applied, 9, "applied", message))
        return 1;
    for (int i = 0; i < 12; i++) {
        snprintf(name, sizeof name, "state[%d]", i);
        if (check_output(state->state[i], values, outputs[i], name, message))
            return 1;
    }
    for (int i = 0; i < FIN_COUNT; i++) {
        snprintf(name, sizeof name, "actuators[%d]", i);
        if (state->actuated ? fin_actuator_check(&state->actuators[i], &built->actuators[i], name, message)
                            : SAME(actuators[i]))
            return 1;
        snprintf(name, sizeof name, "applied[%d]", i);
        double limit = state->actuated ? state->actuators[i].limit : state->fin_limit;
        if (state->limited && check_within(state->applied[i], -limit, limit, name, message))
            return 1;
    }
    return 0;
}
