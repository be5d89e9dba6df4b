"""The Contact FMU's 1 kHz step as hand-written C (gcc, cached like models.native): models.contact's float form in one call.

`relative_motion_floats`, `port_work_step_floats` and `contact_step_floats` of models.contact, with the adapter's
bookkeeping around them (the wrench history of the bodies' ledger, the two energy outputs, the peaks), written once in
C, operation for operation: the same IEEE operations in the same order where the float form computes on Python floats,
and pinocchio's own log3 / exp3 (pinocchio 4.1, src/spatial/log.hxx and explog.hxx, every branch) where it calls them.
The float form's four numpy products (3 x 3 by 3 x 3 or by 3) round as numpy's OpenBLAS kernel does, and that depends
on the CPU (the AVX2 / AVX-512 kernels fuse multiply-adds): `probe_mode` finds out once which of the two roundings
numpy uses here, and the C does the same. Where it finds one (on this project's machines: the fused one), the compiled
step gives the float form's numbers bit for bit; else plain sums, equal to round-off. tests/models/test_contact_native.py
drives both forms through every branch (free, each pad, the palm, engagement, grasp, force and torque slip, release,
log3 near pi, zero and NaN quaternions) and holds them to 1e-12 relative, and to bit for bit where the probe found the
rounding.

One call per step: the C reads the input ports and writes the output ports in place through a table of pointers to
the port arrays the adapter is handed (float64 or bool arrays, no copies), and keeps everything that evolves in one
flat float64 state buffer (layout below; `state_from_dict` / `state_to_dict` convert to the adapter's JSON state).

The library is compiled once per source version (this file holds the C) into models.native's cache directory, or
found next to models.native in `_native/` where an FMU carries it; without gcc, or with HILS_NATIVE=0 or
HILS_CONTACT_NATIVE=0, `compiled_step` returns None and the adapter runs the float form.
"""
from __future__ import annotations

import ctypes
import hashlib
import operator
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

NAME = "contact_step"
CFLAGS = ("-O2", "-shared", "-fPIC", "-ffp-contract=off")  # no fused multiply-add, no fast-math: the float form's ops
INPUTS = ("p_H_E", "quat_H_E", "v_E_H", "p_H_G", "quat_H_G", "v_G_H", "width", "grip_force", "grasped")
IN_SIZES = (3, 4, 6, 3, 4, 6, 1, 1, 1)
OUTPUTS = ("wrench_E", "wrench_G", "object_width", "in_contact", "engaged", "slipping", "energy_dissipated",
           "energy_port_dissipated", "energy_injected", "energy_stored", "peak_force", "peak_torque")
OUT_SIZES = (6, 6, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1)
PARAMS = ("bar_radius", "bar_half_length", "finger_depth", "finger_half_width", "finger_thickness", "k_pen", "d_pen",
          "k_lin", "d_lin", "k_rot", "d_rot", "mu", "friction_radius")
# state buffer layout (float64): flags are 0.0 / 1.0
S_ENGAGED, S_REST_P, S_REST_R, S_DISSIPATED, S_STORED, S_WORK_IN, S_SLIPPING = 0, 1, 4, 13, 14, 15, 16
S_LG_WORK, S_LG_HAS, S_LG_P, S_LG_R = 17, 18, 19, 22            # the bodies' ledger: work, last pose valid, p, R
S_H0_HAS, S_H0, S_H1_HAS, S_H1, S_PEAK = 31, 32, 38, 39, 45     # wrench history (two calls ago, last call), peaks
S_H = 47                                                        # the step size of this call
N_STATE = 48

C_SOURCE = r"""
#include <math.h>
#include <float.h>

enum { P_BR, P_BHL, P_FD, P_FHW, P_FT, P_KPEN, P_DPEN, P_KLIN, P_DLIN, P_KROT, P_DROT, P_MU, P_FR, P_FUSED };
enum { S_ENGAGED = 0, S_REST_P = 1, S_REST_R = 4, S_DISSIPATED = 13, S_STORED = 14, S_WORK_IN = 15, S_SLIPPING = 16,
       S_LG_WORK = 17, S_LG_HAS = 18, S_LG_P = 19, S_LG_R = 22, S_H0_HAS = 31, S_H0 = 32, S_H1_HAS = 38, S_H1 = 39,
       S_PEAK = 45, S_H = 47 };

static double rd(void *const *io, const int *kind, int port, int i)
{
    if (kind[port]) return (double)(((const unsigned char *)io[port])[i] != 0);
    return ((const double *)io[port])[i];
}

static void wr(void *const *io, const int *kind, int port, int i, double v)
{
    if (kind[port]) ((unsigned char *)io[port])[i] = (unsigned char)(v != 0.0);
    else ((double *)io[port])[i] = v;
}

/* models.contact._rotation_floats: quaternion [x y z w] / |q| to a row-major rotation (NaN for a zero quaternion) */
static void rotation(const double *q, double *R)
{
    double x = q[0], y = q[1], z = q[2], w = q[3];
    double n = sqrt(x * x + y * y + z * z + w * w);
    if (n == 0.0) { x = y = z = w = NAN; }
    else { x = x / n; y = y / n; z = z / n; w = w / n; }
    R[0] = 1.0 - 2.0 * (y * y + z * z); R[1] = 2.0 * (x * y - z * w); R[2] = 2.0 * (x * z + y * w);
    R[3] = 2.0 * (x * y + z * w); R[4] = 1.0 - 2.0 * (x * x + z * z); R[5] = 2.0 * (y * z - x * w);
    R[6] = 2.0 * (x * z - y * w); R[7] = 2.0 * (y * z + x * w); R[8] = 1.0 - 2.0 * (x * x + y * y);
}

/* numpy's products of 3 x 3 matrices and vectors as the float form gets them: numpy hands them to OpenBLAS, whose
   kernel (picked by CPU) may fuse multiply-adds; `fused` (probed once from numpy, models.contact_native.probe_mode)
   selects the rounding of the fused kernels (AVX2 / AVX-512 OpenBLAS), else the plain sums in order */
/* A B for row-major 3 x 3; trans_a: A^T B; trans_b: A B^T */
static void matmul(const double *A, int trans_a, const double *B, int trans_b, double *C, int fused)
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double a[3], b[3];
            for (int k = 0; k < 3; k++) {
                a[k] = trans_a ? A[3 * k + i] : A[3 * i + k];
                b[k] = trans_b ? B[3 * j + k] : B[3 * k + j];
            }
            C[3 * i + j] = fused ? fma(a[2], b[2], fma(a[1], b[1], a[0] * b[0])) : a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        }
}

/* A x for a row-major 3 x 3 A */
static void matvec(const double *A, const double *x, double *out, int fused)
{
    for (int i = 0; i < 3; i++) {
        const double *a = A + 3 * i;
        out[i] = fused ? fma(a[2], x[2], fma(a[0], x[0], a[1] * x[1])) : a[0] * x[0] + a[1] * x[1] + a[2] * x[2];
    }
}

/* the products above in a given mode, for probe_mode */
int contact_products(int mode, const double *A, const double *B, double *C_ab, double *C_atb, double *C_abt,
                     const double *x, double *Ax)
{
    matmul(A, 0, B, 0, C_ab, mode);
    matmul(A, 1, B, 0, C_atb, mode);
    matmul(A, 0, B, 1, C_abt, mode);
    matvec(A, x, Ax, mode);
    return 0;
}

static void rotate(const double *R, const double *x, double *out)
{
    out[0] = R[0] * x[0] + R[1] * x[1] + R[2] * x[2];
    out[1] = R[3] * x[0] + R[4] * x[1] + R[5] * x[2];
    out[2] = R[6] * x[0] + R[7] * x[1] + R[8] * x[2];
}

static double sqnorm3(double a, double b, double c) { return a * a + b * b + c * c; }

/* pinocchio internal::compute_theta_axis<i0> on the column-major matrix M(i, j) = Rn[i][j] */
static void theta_axis(int i0, double val, const double Rn[3][3], double *angle, double *axis)
{
    int i1 = (i0 + 1) % 3, i2 = (i0 + 2) % 3;
    double s = sqrt(val + DBL_EPSILON + DBL_EPSILON * DBL_EPSILON) * (Rn[i2][i1] >= Rn[i1][i2] ? 1.0 : -1.0);
    axis[i0] = s / 2.0;
    axis[i1] = 1.0 / (2.0 * s) * (Rn[i1][i0] + Rn[i0][i1]);
    axis[i2] = 1.0 / (2.0 * s) * (Rn[i2][i0] + Rn[i0][i2]);
    double w = 1.0 / (2.0 * s) * (Rn[i2][i1] - Rn[i1][i2]);
    double n = sqrt(sqnorm3(axis[0], axis[1], axis[2]));
    *angle = 2.0 * atan2(n, w);
    axis[0] /= n; axis[1] /= n; axis[2] /= n;
}

/* pinocchio::log3 (log3_impl) of a row-major rotation */
static void log3(const double *R, double *out)
{
    const double eps = DBL_EPSILON, prec = pow(DBL_EPSILON, 1.0 / 3.0);
    double Rn[3][3];
    /* renormalize_rotation_matrix: columns 0 and 1 normalised, col2 = col0 x col1, col0 = col1 x col2 */
    double c0[3] = {R[0], R[3], R[6]}, c1[3] = {R[1], R[4], R[7]}, c2[3];
    double n0 = sqrt(sqnorm3(c0[0], c0[1], c0[2])), n1 = sqrt(sqnorm3(c1[0], c1[1], c1[2]));
    for (int i = 0; i < 3; i++) { c0[i] = c0[i] / n0; c1[i] = c1[i] / n1; }
    c2[0] = c0[1] * c1[2] - c0[2] * c1[1]; c2[1] = c0[2] * c1[0] - c0[0] * c1[2]; c2[2] = c0[0] * c1[1] - c0[1] * c1[0];
    c0[0] = c1[1] * c2[2] - c1[2] * c2[1]; c0[1] = c1[2] * c2[0] - c1[0] * c2[2]; c0[2] = c1[0] * c2[1] - c1[1] * c2[0];
    for (int i = 0; i < 3; i++) { Rn[i][0] = c0[i]; Rn[i][1] = c1[i]; Rn[i][2] = c2[i]; }
    const double tr = Rn[0][0] + (Rn[1][1] + Rn[2][2]);
    const double cos_value = (tr - 1.0) / 2.0;
    if (!(cos_value >= -1.0 + prec)) {  /* theta near pi: the singular form */
        double val[3], ax[3][3], th[3];
        for (int k = 0; k < 3; k++) val[k] = 2.0 * Rn[k][k] - tr + 1.0;
        for (int k = 0; k < 3; k++) theta_axis(k, val[k], Rn, &th[k], ax[k]);
        int k = val[0] >= val[1] ? (val[0] >= val[2] ? 0 : 2) : (val[1] >= val[2] ? 1 : 2);
        for (int i = 0; i < 3; i++) out[i] = th[k] * ax[k][i];
        return;
    }
    const double acos_expansion = sqrt(2.0 * (1.0 - cos_value) + eps * eps);
    const double theta = tr <= 3.0 - prec ? (tr >= -1.0 + prec ? acos(cos_value) : M_PI - acos_expansion)
                                          : acos_expansion;
    double a[3] = {0.5 * (Rn[2][1] - Rn[1][2]), 0.5 * (Rn[0][2] - Rn[2][0]), 0.5 * (Rn[1][0] - Rn[0][1])};
    const double n2 = sqnorm3(a[0], a[1], a[2]);
    const double t = theta >= prec ? theta / sin(theta) : 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0;
    for (int i = 0; i < 3; i++) out[i] = t * a[i];
}

/* pinocchio::exp3 to a row-major rotation */
static void exp3(const double *v, double *R)
{
    const double eps = DBL_EPSILON, prec = pow(DBL_EPSILON, 1.0 / 4.0);
    const double t2 = sqnorm3(v[0], v[1], v[2]) + eps * eps;
    const double t = sqrt(t2);
    double st = sin(t), ct = cos(t);
    const double a2 = t > prec ? (1.0 - ct) / t2 : 0.5 - t2 / 24.0;
    const double a1 = t > prec ? st / t : 1.0 - t2 / 6.0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) R[3 * i + j] = (a2 * v[i]) * v[j];
    R[1] -= a1 * v[2]; R[3] += a1 * v[2]; R[2] += a1 * v[1]; R[6] -= a1 * v[1]; R[5] -= a1 * v[0]; R[7] += a1 * v[0];
    ct = t > prec ? ct : 1.0 - t2 / 2.0;
    R[0] += ct; R[4] += ct; R[8] += ct;
}

/* models.contact._penalty_floats: force on the bar (E axes); returns the spring energy */
static double penalty(const double *p, const double *r, const double *vr, double width, double *f)
{
    double energy = 0.0;
    f[0] = f[1] = f[2] = 0.0;
    if (fabs(r[0]) > p[P_FHW] + p[P_BHL]) return 0.0;
    if (-p[P_FD] <= r[2] + p[P_BR] && r[2] - p[P_BR] <= 0.0) {
        for (int k = 0; k < 2; k++) {
            double side = k == 0 ? 1.0 : -1.0;
            double delta = side * r[1] + p[P_BR] - 0.5 * width;
            if (0.0 < delta && delta < p[P_FT] + 2.0 * p[P_BR]) {
                double rate = side * vr[1];
                double fn = p[P_KPEN] * delta + p[P_DPEN] * rate;
                if (0.0 > fn) fn = 0.0;  /* max(fn, 0.0) */
                f[1] -= side * fn;
                energy += 0.5 * p[P_KPEN] * delta * delta;
            }
        }
    }
    double delta = -p[P_FD] - (r[2] - p[P_BR]);
    if (0.0 < delta && delta < p[P_FT] + 2.0 * p[P_BR] && fabs(r[1]) < 0.5 * width) {
        double fn = p[P_KPEN] * delta - p[P_DPEN] * vr[2];
        if (0.0 > fn) fn = 0.0;
        f[2] += fn;
        energy += 0.5 * p[P_KPEN] * delta * delta;
    }
    return energy;
}

int contact_step(void *const *io, const int *kind, double *s, const double *p)
{
    void *const *out = io + 9;
    const int *okind = kind + 9;
    const double h = s[S_H];
    const int fused = p[P_FUSED] != 0.0;
    double q[4], RE[9], RG[9], e[3], g[3], ve[6], vg[6];
    for (int i = 0; i < 3; i++) { e[i] = rd(io, kind, 0, i); g[i] = rd(io, kind, 3, i); }
    for (int i = 0; i < 4; i++) q[i] = rd(io, kind, 1, i);
    rotation(q, RE);
    for (int i = 0; i < 4; i++) q[i] = rd(io, kind, 4, i);
    rotation(q, RG);
    for (int i = 0; i < 6; i++) { ve[i] = rd(io, kind, 2, i); vg[i] = rd(io, kind, 5, i); }
    const double width_in = rd(io, kind, 6, 0), grip_force = rd(io, kind, 7, 0);
    const int grasped = rd(io, kind, 8, 0) != 0.0;
    /* relative_motion_floats */
    double d[3] = {g[0] - e[0], g[1] - e[1], g[2] - e[2]};
    double a[3] = {vg[0] - ve[0] - (ve[4] * d[2] - ve[5] * d[1]), vg[1] - ve[1] - (ve[5] * d[0] - ve[3] * d[2]),
                   vg[2] - ve[2] - (ve[3] * d[1] - ve[4] * d[0])};
    double b[3] = {vg[3] - ve[3], vg[4] - ve[4], vg[5] - ve[5]};
    double REG[9], r[3], vr[3], wr_[3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            REG[3 * i + j] = RE[i] * RG[j] + RE[3 + i] * RG[3 + j] + RE[6 + i] * RG[6 + j];
    for (int i = 0; i < 3; i++) {
        r[i] = RE[i] * d[0] + RE[3 + i] * d[1] + RE[6 + i] * d[2];
        vr[i] = RE[i] * a[0] + RE[3 + i] * a[1] + RE[6 + i] * a[2];
        wr_[i] = RE[i] * b[0] + RE[3 + i] * b[1] + RE[6 + i] * b[2];
    }
    /* port_work_step_floats with the wrench of two calls ago */
    if (s[S_LG_HAS] != 0.0 && s[S_H0_HAS] != 0.0) {
        double M[9], dl[3], dp[3], dth[3], lg[3];
        for (int i = 0; i < 3; i++) dl[i] = r[i] - s[S_LG_P + i];
        rotate(RE, dl, dp);
        matmul(REG, 0, s + S_LG_R, 1, M, fused);
        log3(M, lg);
        rotate(RE, lg, dth);
        const double *w = s + S_H0;
        s[S_LG_WORK] += -(w[0] * dp[0] + w[1] * dp[1] + w[2] * dp[2] + (w[3] * dth[0] + w[4] * dth[1] + w[5] * dth[2]));
    }
    s[S_LG_HAS] = 1.0;
    for (int i = 0; i < 3; i++) s[S_LG_P + i] = r[i];
    for (int i = 0; i < 9; i++) s[S_LG_R + i] = REG[i];
    /* contact_step_floats */
    const int across = fabs(REG[3]) < 0.5;
    const int inside_depth = -p[P_FD] + p[P_BR] <= r[2] && r[2] <= 0.0;
    const int along = fabs(r[0]) <= p[P_FHW] + p[P_BHL];
    const int between = fabs(r[1]) < 0.5 * width_in;
    const double width = (inside_depth && across && along && between) ? 2.0 * p[P_BR] : 0.0;
    if (grasped && s[S_ENGAGED] == 0.0 && width > 0.0) {
        s[S_ENGAGED] = 1.0;
        for (int i = 0; i < 3; i++) s[S_REST_P + i] = r[i];
        for (int i = 0; i < 9; i++) s[S_REST_R + i] = REG[i];
    }
    if (s[S_ENGAGED] != 0.0 && !grasped) s[S_ENGAGED] = 0.0;
    double f[3], t[3];
    if (s[S_ENGAGED] != 0.0) {
        const double *pr = s + S_REST_P, *rest_R = s + S_REST_R;
        double e_p[3] = {r[0] - pr[0], r[1] - pr[1], r[2] - pr[2]}, M[9], lg[3], e_R[3];
        matmul(rest_R, 1, REG, 0, M, fused);
        log3(M, lg);
        matvec(rest_R, lg, e_R, fused);
        const double k_lin = p[P_KLIN], k_rot = p[P_KROT], d_lin = p[P_DLIN], d_rot = p[P_DROT];
        for (int i = 0; i < 3; i++) { f[i] = -k_lin * e_p[i] + -d_lin * vr[i]; t[i] = -k_rot * e_R[i] + -d_rot * wr_[i]; }
        const double f_cap = p[P_MU] * 2.0 * grip_force;
        const double t_cap = f_cap * p[P_FR];
        s[S_SLIPPING] = 0.0;
        const double nf = sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
        const double nt = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
        if (nf > f_cap) {
            s[S_SLIPPING] = 1.0;
            const double c = f_cap / nf;
            for (int i = 0; i < 3; i++) f[i] = c * f[i];
            for (int i = 0; i < 3; i++) e_p[i] = -f[i] / k_lin;
            for (int i = 0; i < 3; i++) s[S_REST_P + i] = r[i] - e_p[i];
        }
        if (nt > t_cap) {
            s[S_SLIPPING] = 1.0;
            const double c = t_cap / nt;
            double E[9], v[3];
            for (int i = 0; i < 3; i++) t[i] = c * t[i];
            for (int i = 0; i < 3; i++) e_R[i] = -t[i] / k_rot;
            for (int i = 0; i < 3; i++) v[i] = -e_R[i];
            exp3(v, E);
            matmul(E, 0, REG, 0, s + S_REST_R, fused);
        }
        s[S_STORED] = 0.5 * k_lin * (e_p[0] * e_p[0] + e_p[1] * e_p[1] + e_p[2] * e_p[2])
                      + 0.5 * k_rot * (e_R[0] * e_R[0] + e_R[1] * e_R[1] + e_R[2] * e_R[2]);
    } else {
        s[S_SLIPPING] = 0.0;
        s[S_STORED] = penalty(p, r, vr, width_in, f);
        t[0] = t[1] = t[2] = 0.0;
    }
    s[S_WORK_IN] += -h * (f[0] * vr[0] + f[1] * vr[1] + f[2] * vr[2] + (t[0] * wr_[0] + t[1] * wr_[1] + t[2] * wr_[2]));
    s[S_DISSIPATED] = s[S_WORK_IN] - s[S_STORED];
    double F[3], T[3];
    rotate(RE, f, F);
    rotate(RE, t, T);
    double wG[6] = {F[0], F[1], F[2], T[0], T[1], T[2]};
    double wE[6] = {-F[0], -F[1], -F[2], -(T[0] + (d[1] * F[2] - d[2] * F[1])), -(T[1] + (d[2] * F[0] - d[0] * F[2])),
                    -(T[2] + (d[0] * F[1] - d[1] * F[0]))};
    /* the adapter: history, outputs, peaks */
    s[S_H0_HAS] = s[S_H1_HAS];
    for (int i = 0; i < 6; i++) s[S_H0 + i] = s[S_H1 + i];
    s[S_H1_HAS] = 1.0;
    for (int i = 0; i < 6; i++) s[S_H1 + i] = wG[i];
    wr(out, okind, 7, 0, s[S_LG_WORK] - s[S_STORED]);
    wr(out, okind, 8, 0, s[S_WORK_IN] - s[S_LG_WORK]);
    for (int i = 0; i < 6; i++) { wr(out, okind, 1, i, wG[i]); wr(out, okind, 0, i, wE[i]); }
    wr(out, okind, 2, 0, width);
    wr(out, okind, 3, 0, wG[0] != 0.0 || wG[1] != 0.0 || wG[2] != 0.0);
    wr(out, okind, 4, 0, s[S_ENGAGED]);
    wr(out, okind, 5, 0, s[S_SLIPPING]);
    wr(out, okind, 6, 0, s[S_DISSIPATED]);
    wr(out, okind, 9, 0, s[S_STORED]);
    const double pf = sqrt(wE[0] * wE[0] + wE[1] * wE[1] + wE[2] * wE[2]);
    const double pt = sqrt(wE[3] * wE[3] + wE[4] * wE[4] + wE[5] * wE[5]);
    if (pf > s[S_PEAK]) s[S_PEAK] = pf;          /* Python's max(peak, x): x only when larger */
    if (pt > s[S_PEAK + 1]) s[S_PEAK + 1] = pt;
    wr(out, okind, 10, 0, s[S_PEAK]);
    wr(out, okind, 11, 0, s[S_PEAK + 1]);
    return 0;
}
"""


def key() -> str:
    """Names the compiled library: this file (it holds the C) and the compiler flags."""
    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(" ".join(CFLAGS).encode())
    return h.hexdigest()[:16]


def library_path() -> Path | None:
    """The compiled library for this source, if one exists (models/_native/ as an FMU carries it, else the cache)."""
    from models import native

    fname = f"{NAME}_{key()}.so"
    for d in (Path(native.__file__).resolve().parent / "_native", native.cache_dir()):
        if (d / fname).is_file():
            return d / fname
    return None


def compile_library(dest_dir: Path | None = None) -> Path | None:
    """Compile C_SOURCE into dest_dir (default: models.native's cache); None without gcc. Parallel builds are safe
    (the library appears by an atomic rename)."""
    from models import native

    cc = shutil.which(os.environ.get("CC", "gcc"))
    if cc is None:
        return None
    dest_dir = Path(dest_dir) if dest_dir is not None else native.cache_dir()
    dest_dir.mkdir(parents=True, exist_ok=True)
    target = dest_dir / f"{NAME}_{key()}.so"
    if target.is_file():
        return target
    with tempfile.TemporaryDirectory(prefix="hils_native_") as td:
        src, lib = Path(td) / f"{NAME}.c", Path(td) / f"{NAME}.so"
        src.write_text(C_SOURCE)
        subprocess.run([cc, *CFLAGS, "-o", str(lib), str(src), "-lm"], check=True, capture_output=True)
        partial = dest_dir / f".{target.name}.{os.getpid()}.partial"
        shutil.copyfile(lib, partial)
        os.replace(partial, target)
    return target


def pack_params(p, fused: bool) -> np.ndarray:
    return np.array([float(getattr(p, n)) for n in PARAMS] + [float(fused)])


def probe_mode(lib: ctypes.CDLL) -> bool | None:
    """Whether numpy's 3 x 3 products (A B, A^T B, A B^T, A x) round here as the fused kernels do (True), as plain sums in
    order (False), or neither (None: the compiled step then uses plain sums and agrees with the float form to
    round-off). Fixed random operands, compared bit for bit."""
    rng = np.random.default_rng(20240607)
    dp = ctypes.POINTER(ctypes.c_double)
    found = {True: True, False: True}
    for _ in range(16):
        A, B, x = rng.normal(size=(3, 3)), rng.normal(size=(3, 3)), rng.normal(size=3)
        want = (A @ B, A.T @ B, A @ B.T, A @ x)
        for mode in (True, False):
            got = [np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3)]
            lib.contact_products(ctypes.c_int(mode), *(a.ctypes.data_as(dp) for a in (A, B, *got[:3], x, got[3])))
            found[mode] = found[mode] and all(np.array_equal(g, w) for g, w in zip(got, want))
    return True if found[True] else False if found[False] else None


_MODE: dict[str, bool | None] = {}  # library path -> probe_mode (once per process)


def state_to_dict(s: np.ndarray) -> dict:
    """The state buffer as the Contact adapter's JSON state (the float form's layout)."""
    v = s.tolist()
    return {"ledger": [v[S_LG_WORK], v[S_LG_P:S_LG_P + 3] if v[S_LG_HAS] else None,
                       [v[S_LG_R:S_LG_R + 3], v[S_LG_R + 3:S_LG_R + 6], v[S_LG_R + 6:S_LG_R + 9]] if v[S_LG_HAS]
                       else None],
            "history": [v[S_H0:S_H0 + 6] if v[S_H0_HAS] else None, v[S_H1:S_H1 + 6] if v[S_H1_HAS] else None],
            "peak": v[S_PEAK:S_PEAK + 2], "engaged": bool(v[S_ENGAGED]), "rest_p": v[S_REST_P:S_REST_P + 3],
            "rest_R": [v[S_REST_R:S_REST_R + 3], v[S_REST_R + 3:S_REST_R + 6], v[S_REST_R + 6:S_REST_R + 9]],
            "dissipated": v[S_DISSIPATED], "stored": v[S_STORED], "slipping": bool(v[S_SLIPPING]),
            "work_in": v[S_WORK_IN]}


def state_from_dict(state: dict, s: np.ndarray) -> None:
    """Write the adapter's JSON state into the state buffer."""
    w, lp, lr = state["ledger"]
    s[:] = 0.0
    s[S_LG_WORK] = w
    if lp is not None and lr is not None:
        s[S_LG_HAS], s[S_LG_P:S_LG_P + 3], s[S_LG_R:S_LG_R + 9] = 1.0, lp, np.asarray(lr, float).reshape(-1)
    for has, at, wrench in ((S_H0_HAS, S_H0, state["history"][0]), (S_H1_HAS, S_H1, state["history"][1])):
        if wrench is not None:
            s[has], s[at:at + 6] = 1.0, wrench
    s[S_PEAK:S_PEAK + 2] = state["peak"]
    s[S_ENGAGED], s[S_SLIPPING] = float(bool(state["engaged"])), float(bool(state["slipping"]))
    s[S_REST_P:S_REST_P + 3] = state["rest_p"]
    s[S_REST_R:S_REST_R + 9] = np.asarray(state["rest_R"], float).reshape(-1)
    s[S_DISSIPATED], s[S_STORED], s[S_WORK_IN] = state["dissipated"], state["stored"], state["work_in"]


def initial_state() -> np.ndarray:
    s = np.zeros(N_STATE)
    s[S_REST_R:S_REST_R + 9] = np.eye(3).reshape(-1)
    return s


class CompiledStep:
    """`step(u, y, h)`: one Contact step through the C, on the port dicts (inputs read and outputs written in place).

    It binds to the port arrays of the dicts it is handed (pointers to their data: float64 or bool arrays used as
    they are, anything else through a float64 copy) and binds again when the dicts or an array change."""

    def __init__(self, lib: Path, params):
        self._lib = ctypes.CDLL(str(lib))
        self._fn = self._lib.contact_step
        self._fn.restype = ctypes.c_int
        self.source = str(lib)
        if str(lib) not in _MODE:
            _MODE[str(lib)] = probe_mode(self._lib)
        self.bit_for_bit = _MODE[str(lib)] is not None  # numpy's products reproduced (see probe_mode)
        self.state = initial_state()
        self.par = pack_params(params, bool(_MODE[str(lib)]))
        self._ptrs = (ctypes.c_void_p * (len(INPUTS) + len(OUTPUTS)))()
        self._kinds = (ctypes.c_int * (len(INPUTS) + len(OUTPUTS)))()
        dp = ctypes.POINTER(ctypes.c_double)
        self._args = (self._ptrs, self._kinds, self.state.ctypes.data_as(dp), self.par.ctypes.data_as(dp))
        self._get_in, self._get_out = operator.itemgetter(*INPUTS), operator.itemgetter(*OUTPUTS)
        self._in, self._out = (None,) * len(INPUTS), (None,) * len(OUTPUTS)  # the port arrays bound to
        self._copy_in: list = []   # (port array, float64 staging array) for ports of another dtype or layout
        self._copy_out: list = []

    def reset(self) -> None:
        self.state[:] = initial_state()

    def _bind(self, u, y) -> None:
        arrays = self._get_in(u) + self._get_out(y)
        self._copy_in, self._copy_out = [], []
        for i, (a, size) in enumerate(zip(arrays, IN_SIZES + OUT_SIZES)):
            direct = (isinstance(a, np.ndarray) and a.ndim == 1 and a.size == size and a.flags.c_contiguous
                      and (i < len(INPUTS) or a.flags.writeable) and a.dtype in (np.float64, np.bool_))
            if direct:
                self._ptrs[i], self._kinds[i] = a.ctypes.data, int(a.dtype == np.bool_)
            else:
                stage = np.zeros(size)
                self._ptrs[i], self._kinds[i] = stage.ctypes.data, 0
                (self._copy_in if i < len(INPUTS) else self._copy_out).append((a, stage))
        self._in, self._out = arrays[:len(INPUTS)], arrays[len(INPUTS):]

    def step(self, u, y, h: float) -> None:
        if not (all(map(operator.is_, self._in, self._get_in(u))) and all(map(operator.is_, self._out,
                                                                             self._get_out(y)))):
            self._bind(u, y)
        for a, stage in self._copy_in:
            stage[:] = a
        self.state[S_H] = h
        self._fn(*self._args)
        for a, stage in self._copy_out:
            a[:] = stage


def compiled_step(params, compile_if_missing: bool = True) -> CompiledStep | None:
    """The compiled Contact step for these parameters (compiled once if needed); None without a compiler or with
    HILS_NATIVE=0 / HILS_CONTACT_NATIVE=0."""
    from models import native

    if not native.enabled() or os.environ.get("HILS_CONTACT_NATIVE", "1") == "0":
        return None
    lib = library_path()
    if lib is None and compile_if_missing:
        try:
            lib = compile_library()
        except (OSError, subprocess.CalledProcessError):
            lib = None
    return CompiledStep(lib, params) if lib is not None else None
