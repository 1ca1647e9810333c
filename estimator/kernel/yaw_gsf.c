/* The yaw filters of estimator/yaw_gsf.py in C (declarations and the why in yaw_gsf.h).
 *
 * Order of operations: Python's left to right, as written in yaw_gsf.py; where yaw_gsf.py calls numpy on arrays,
 * the order numpy's build uses, measured on the project's x86_64 wheels (numpy 2.4, OpenBLAS): a 3x3 @ 3x3 matmul
 * (dgemm) and the batched (n, 3, 2) @ (n, 2, k) ones chain fused multiply-adds over k in order; a 3x3 @ 3 (dgemv)
 * sums fma(a2, b2, fma(a0, b0, a1 b1)); a transposed 3x3 @ 3, np.dot, np.linalg.norm, np.sum over 5 and the
 * einsum of the NIS sum in order without fusing; np.sin, cos, exp, arctan2 and sqrt are libm's. On another BLAS
 * the products differ in the last bit (the parity test's tolerance). fma() is explicit (the build has
 * -ffp-contract=off: nothing else is fused). math.hypot is CPython's own algorithm, not libm's: py_hypot below.
 */
#include "yaw_gsf.h"

#include <math.h>
#include <string.h>

static const double PI = 3.141592653589793;     /* math.pi */
static const double TWO_PI = 6.283185307179586; /* 2.0 * math.pi */
static const double G0 = 9.80665;

/* Python's float % (and numpy's remainder): the sign of the divisor */
static double py_mod(double a, double b)
{
    double m = fmod(a, b);
    if (m != 0.0) {
        if ((b < 0.0) != (m < 0.0))
            m += b;
    } else {
        m = copysign(0.0, b);
    }
    return m;
}

/* yaw_gsf._wrap */
static double wrap(double a) { return py_mod(a + PI, TWO_PI) - PI; }

static double py_min(double a, double b) { return b < a ? b : a; } /* Python's min(a, b) */
static double py_max(double a, double b) { return b > a ? b : a; } /* Python's max(a, b) */

/* CPython 3.11's math.hypot of two finite numbers (Modules/mathmodule.c, vector_norm): the scaled squares summed
 * with their rounding errors carried, one differential correction; libm's hypot differs in the last bit */
typedef struct {
    double hi, lo;
} dl;

static dl dl_fast_sum(double a, double b)
{
    double x = a + b;
    double y = (a - x) + b;
    dl r = {x, y};
    return r;
}

static dl dl_split(double x)
{
    double t = x * 134217729.0; /* Veltkamp's constant, 2**27 + 1 */
    double hi = t - (t - x);
    dl r = {hi, x - hi};
    return r;
}

static dl dl_mul(double x, double y)
{
    dl xx = dl_split(x), yy = dl_split(y);
    double p = xx.hi * yy.hi;
    double q = xx.hi * yy.lo + xx.lo * yy.hi;
    double z = p + q;
    double zz = p - z + q + xx.lo * yy.lo;
    dl r = {z, zz};
    return r;
}

static double vector_norm2(double a, double b)
{
    double vec[2] = {fabs(a), fabs(b)};
    double max = vec[0] > vec[1] ? vec[0] : vec[1];
    if (isinf(vec[0]) || isinf(vec[1]))
        return INFINITY;
    if (isnan(vec[0]) || isnan(vec[1]))
        return NAN;
    if (max == 0.0)
        return max;
    int max_e;
    frexp(max, &max_e);
    if (max_e < -1023) { /* subnormals: scaled to normals first */
        return 2.2250738585072014e-308 * vector_norm2(vec[0] / 2.2250738585072014e-308, vec[1] / 2.2250738585072014e-308);
    }
    double scale = ldexp(1.0, -max_e);
    double csum = 1.0, frac1 = 0.0, frac2 = 0.0;
    for (int i = 0; i < 2; i++) {
        double x = vec[i] * scale;
        dl pr = dl_mul(x, x);
        dl sm = dl_fast_sum(csum, pr.hi);
        csum = sm.hi;
        frac1 += pr.lo;
        frac2 += sm.lo;
    }
    double h = sqrt(csum - 1.0 + (frac1 + frac2));
    dl pr = dl_mul(-h, h);
    dl sm = dl_fast_sum(csum, pr.hi);
    csum = sm.hi;
    frac1 += pr.lo;
    frac2 += sm.lo;
    double x = csum - 1.0 + (frac1 + frac2);
    h += x / (2.0 * h);
    return h / scale;
}

static double py_hypot(double a, double b) { return vector_norm2(a, b); }

/* yaw_gsf._yaw_of of one C_nb */
static double yaw_of(const double *C)
{
    return fabs(C[6]) > 0.9 ? atan2(-C[1], C[4]) : atan2(C[3], C[0]);
}

/* rotation.euler_to_dcm */
static void euler_to_dcm(double roll, double pitch, double yaw, double *C)
{
    double cr = cos(roll), sr = sin(roll), cp = cos(pitch), sp = sin(pitch), cy = cos(yaw), sy = sin(yaw);
    C[0] = cp * cy;
    C[1] = sr * sp * cy - cr * sy;
    C[2] = cr * sp * cy + sr * sy;
    C[3] = cp * sy;
    C[4] = sr * sp * sy + cr * cy;
    C[5] = cr * sp * sy - sr * cy;
    C[6] = -sp;
    C[7] = sr * cp;
    C[8] = cr * cp;
}

/* C.T @ a of a 3x3 C (numpy: in order, not fused) */
static void mtv(const double *C, const double *a, double *out)
{
    for (int i = 0; i < 3; i++)
        out[i] = C[i] * a[0] + C[3 + i] * a[1] + C[6 + i] * a[2];
}

/* yaw_gsf._rotation */
static void rotation(double x, double y, double z, double *R)
{
    double a2 = x * x + y * y + z * z, s, c;
    if (a2 < 1e-16) {
        s = 1.0 - a2 / 6.0;
        c = 0.5 - a2 / 24.0;
    } else {
        double a = sqrt(a2);
        s = sin(a) / a;
        c = (1.0 - cos(a)) / a2;
    }
    R[0] = 1.0 - c * (y * y + z * z);
    R[1] = -s * z + c * x * y;
    R[2] = s * y + c * x * z;
    R[3] = s * z + c * x * y;
    R[4] = 1.0 - c * (x * x + z * z);
    R[5] = -s * x + c * y * z;
    R[6] = -s * y + c * x * z;
    R[7] = s * x + c * y * z;
    R[8] = 1.0 - c * (x * x + y * y);
}

/* YawGsf._align_tilt */
static void align_tilt(an_gsf *g, const double *f_b)
{
    double a[3] = {0.0, 0.0, 0.0}, up[3], C_lb[9], t[3];
    if (g->forward_motion)
        memcpy(a, g->accel_track, sizeof a);
    memcpy(up, f_b, sizeof up);
    double roll = 0.0, pitch = 0.0;
    for (int k = 0; k < 20; k++) {
        roll = atan2(-up[1], -up[2]);
        pitch = atan2(up[0], py_hypot(up[1], up[2]));
        euler_to_dcm(roll, pitch, 0.0, C_lb);
        mtv(C_lb, a, t);
        for (int i = 0; i < 3; i++)
            up[i] = f_b[i] - t[i];
    }
    euler_to_dcm(roll, pitch, 0.0, g->C0);
    for (int m = 0; m < g->n; m++)
        g->psi[m] = 0.0;
    g->tilt_aligned = 1;
}

int an_gsf_predict(an_gsf *g, const double *w, const double *f, double dt)
{
    if (!(dt > 0.0))
        return 0;
    double k_lpf = py_min(10.0 * dt * g->tilt_gain, 1.0);
    if (!g->has_f_lpf) {
        memcpy(g->f_lpf, f, sizeof g->f_lpf);
        g->has_f_lpf = 1;
    } else {
        for (int i = 0; i < 3; i++)
            g->f_lpf[i] = g->f_lpf[i] + k_lpf * (f[i] - g->f_lpf[i]);
    }
    if (!g->tilt_aligned) {
        if (!g->track_valid)
            return 0;
        align_tilt(g, g->f_lpf);
    }
    const double *C = g->C0;
    double grav[3] = {g->f_lpf[0], g->f_lpf[1], g->f_lpf[2]};
    if (g->forward_motion) {
        double yaw0 = fabs(C[6]) <= 0.9 ? atan2(C[3], C[0]) : atan2(-C[1], C[4]);
        const double *at = g->accel_track;
        double cy = cos(yaw0), sy = sin(yaw0);
        double a_n[3] = {cy * at[0] - sy * at[1], sy * at[0] + cy * at[1], at[2]}, t[3];
        mtv(C, a_n, t);
        for (int i = 0; i < 3; i++)
            grav[i] = grav[i] - t[i];
    }
    double gx = grav[0], gy = grav[1], gz = grav[2];
    double norm = sqrt(gx * gx + gy * gy + gz * gz);
    double dx = C[6], dy = C[7], dz = C[8];
    double gain = g->tilt_gain * pow(1.0 - py_min(2.0 * fabs(norm - G0) / G0, 1.0), 2.0) / py_max(norm, 1e-6);
    double corr[3] = {(dy * gz - dz * gy) * gain, (dz * gx - dx * gz) * gain, (dx * gy - dy * gx) * gain};
    double w_norm = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    if (w_norm < g->bias_learn_below_rps) {
        double lim = g->gyro_bias_limit_rps, k = g->gyro_bias_gain * dt;
        for (int i = 0; i < 3; i++) {
            double b = g->gyro_bias_b[i] - corr[i] * k;
            /* np.clip: NaN stays NaN */
            g->gyro_bias_b[i] = b < -lim ? -lim : (b > lim ? lim : b);
        }
    }
    double R[9], Cn[9];
    rotation((w[0] - g->gyro_bias_b[0] + corr[0]) * dt, (w[1] - g->gyro_bias_b[1] + corr[1]) * dt,
             (w[2] - g->gyro_bias_b[2] + corr[2]) * dt, R);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            Cn[3 * i + j] = fma(C[3 * i + 2], R[6 + j], fma(C[3 * i + 1], R[3 + j], C[3 * i] * R[j]));
    memcpy(g->C0, Cn, sizeof Cn);
    g->steps += 1;
    memcpy(g->pend_f, f, sizeof g->pend_f);
    g->pend_dt = dt;
    if (g->steps % 64 == 0)
        return AN_GSF_RENORM;
    an_gsf_predict_ekf(g);
    return 0;
}

void an_gsf_predict_ekf(an_gsf *g)
{
    if (!g->vel_started)
        return;
    const double *C = g->C0, *f = g->pend_f;
    double dt = g->pend_dt;
    double fd[3] = {f[0] * dt, f[1] * dt, f[2] * dt}, v0[3];
    for (int i = 0; i < 3; i++)
        v0[i] = fma(C[3 * i + 2], fd[2], fma(C[3 * i], fd[0], C[3 * i + 1] * fd[1]));
    double yaw_c0 = yaw_of(C);
    double q_v = pow(g->accel_noise_mps2 * dt, 2.0), q_yaw = pow(g->gyro_noise_rps * dt, 2.0);
    for (int m = 0; m < g->n; m++) {
        double c = cos(g->psi[m]), s = sin(g->psi[m]);
        double dvn = c * v0[0] - s * v0[1];
        double dve = s * v0[0] + c * v0[1];
        double *X = g->X + 3 * m, *P = g->P + 9 * m;
        X[0] += dvn;
        X[1] += dve;
        g->accel_model[2 * m] = dvn / dt;
        g->accel_model[2 * m + 1] = dve / dt;
        X[2] = wrap(g->psi[m] + yaw_c0);
        /* P <- F P F^T + Q, F = I but F[0, 2] = -dv_E, F[1, 2] = dv_N: the rows, then the columns */
        double a = -dve, b = dvn;
        for (int j = 0; j < 3; j++) {
            P[j] = P[j] + a * P[6 + j];
            P[3 + j] = P[3 + j] + b * P[6 + j];
        }
        for (int i = 0; i < 3; i++) {
            double c0 = P[3 * i] + a * P[3 * i + 2];
            double c1 = P[3 * i + 1] + b * P[3 * i + 2];
            P[3 * i] = c0;
            P[3 * i + 1] = c1;
        }
        P[0] += q_v;
        P[4] += q_v;
        P[8] += q_yaw;
    }
}

int an_gsf_flush(an_gsf *g, an_state *s)
{
    double d = s->rec_sdt;
    int st = 0;
    if (d > 0.0) {
        double w[3] = {s->rec_sw[0] / d, s->rec_sw[1] / d, s->rec_sw[2] / d};
        double f[3] = {s->rec_sf[0] / d, s->rec_sf[1] / d, s->rec_sf[2] / d};
        st = an_gsf_predict(g, w, f, d);
    }
    for (int i = 0; i < 3; i++)
        s->rec_sw[i] = s->rec_sf[i] = 0.0;
    s->rec_sdt = 0.0;
    return st;
}

/* YawGsf.reset */
static void reset(an_gsf *g)
{
    g->vel_started = 0;
    g->yaw_var = INFINITY;
}

/* YawGsf._start_velocity_fusion */
static void start_velocity_fusion(an_gsf *g, const double *v, double std)
{
    int n = g->n;
    double step = TWO_PI / n, yaw_c0 = yaw_of(g->C0), x0 = -PI + 0.5 * step;
    memset(g->P, 0, sizeof g->P);
    for (int m = 0; m < n; m++) {
        double *X = g->X + 3 * m, *P = g->P + 9 * m;
        X[0] = v[0];
        X[1] = v[1];
        X[2] = x0 + step * (double)m;
        P[0] = P[4] = std * std;
        P[8] = pow(0.5 * step, 2.0);
        g->weights[m] = 1.0 / n;
        g->psi[m] = wrap(X[2] - yaw_c0);
    }
    g->yaw = 0.0;
    g->yaw_var = pow(PI / 2.0, 2.0);
    g->vel_started = 1;
}

int an_gsf_fuse(an_gsf *g, double time, const double *v, double vel_std, double delay_s)
{
    int n = g->n;
    if (g->has_prev && time > g->t_prev) {
        double dt = time - g->t_prev, vm[3], dv[3], a_track[3] = {0.0, 0.0, 0.0};
        for (int i = 0; i < 3; i++) {
            vm[i] = 0.5 * (v[i] + g->v_prev[i]);
            dv[i] = (v[i] - g->v_prev[i]) / dt;
        }
        double u = py_hypot(vm[0], vm[1]);
        if (u > 1.0) { /* below walking pace the track direction means little: no correction */
            a_track[0] = (vm[0] * dv[0] + vm[1] * dv[1]) / u;
            a_track[1] = (vm[0] * dv[1] - vm[1] * dv[0]) / u;
            a_track[2] = dv[2];
        }
        double k = g->track_valid ? py_min(dt / g->accel_filter_s, 1.0) : 1.0;
        for (int i = 0; i < 3; i++)
            g->accel_track[i] = g->accel_track[i] + k * (a_track[i] - g->accel_track[i]);
        g->track_valid = 1;
    }
    memcpy(g->v_prev, v, sizeof g->v_prev);
    g->t_prev = time;
    g->has_prev = 1;
    double std = py_max(vel_std, g->min_vel_std_mps);
    if (!g->vel_started) {
        if (g->tilt_aligned && py_hypot(v[0], v[1]) > std) /* yaw means nothing before the vehicle moves */
            start_velocity_fusion(g, v, std);
        return 0;
    }
    double r = std * std;
    double innov[16][2], Si[16][4], det[16];
    for (int m = 0; m < n; m++) {
        const double *X = g->X + 3 * m, *P = g->P + 9 * m, *am = g->accel_model + 2 * m;
        innov[m][0] = X[0] - am[0] * delay_s - v[0];
        innov[m][1] = X[1] - am[1] * delay_s - v[1];
        /* S = P[0:2, 0:2] + r I (numpy adds r * 0.0 off the diagonal) */
        double S00 = P[0] + r * 1.0, S01 = P[1] + r * 0.0, S10 = P[3] + r * 0.0, S11 = P[4] + r * 1.0;
        det[m] = S00 * S11 - S01 * S10;
        Si[m][0] = S11;
        Si[m][1] = S01;
        Si[m][3] = S00;
    }
    for (int m = 0; m < n; m++) {
        if (!(det[m] > 0.0)) {
            reset(g);
            return AN_GSF_RESET;
        }
    }
    double nis[16];
    double clip = pow(g->innovation_clip_sigma, 2.0);
    for (int m = 0; m < n; m++) {
        double *X = g->X + 3 * m, *P = g->P + 9 * m, *in = innov[m], d = det[m];
        double S01 = Si[m][1];
        double s00 = Si[m][0] / d, s11 = Si[m][3] / d, s01 = -S01 / d;
        double s[4] = {s00, s01, s01, s11};
        double e = 0.0; /* einsum("ni,nij,nj->n"): i outer, j inner */
        for (int i = 0; i < 2; i++)
            for (int j = 0; j < 2; j++)
                e += in[i] * s[2 * i + j] * in[j];
        nis[m] = e;
        double K[6];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 2; j++)
                K[2 * i + j] = fma(P[3 * i + 1], s[2 + j], P[3 * i] * s[j]);
        double scale = e > clip ? sqrt(clip / (e < 1e-300 ? 1e-300 : e)) : 1.0;
        double yaw_old = X[2];
        for (int i = 0; i < 3; i++)
            X[i] -= (K[2 * i] * in[0] + K[2 * i + 1] * in[1]) * scale;
        X[2] = wrap(X[2]);
        double Pn[9];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                Pn[3 * i + j] = P[3 * i + j] - fma(K[2 * i + 1], P[3 + j], K[2 * i] * P[j]);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                P[3 * i + j] = 0.5 * (Pn[3 * i + j] + Pn[3 * j + i]);
        for (int i = 0; i < 3; i++) /* np.maximum: NaN stays NaN */
            P[4 * i] = P[4 * i] < 1e-6 ? 1e-6 : P[4 * i];
        g->psi[m] = wrap(g->psi[m] + wrap(X[2] - yaw_old));
    }
    /* weights: the Gaussian likelihood of each model's innovation (of the prior, before clipping) */
    double w[16];
    int all_floor = 1;
    for (int m = 0; m < n; m++) {
        double density = exp(-0.5 * nis[m]) / (TWO_PI * sqrt(det[m]));
        double x = g->weights[m] * density;
        w[m] = x < 1e-5 ? 1e-5 : x;
        if (!(w[m] <= 1e-5))
            all_floor = 0;
    }
    if (all_floor) { /* every model far off (a collapse): start again from spread yaws */
        reset(g);
        return AN_GSF_RESET;
    }
    double sum = 0.0;
    for (int m = 0; m < n; m++)
        sum += w[m];
    double sw = 0.0, cw = 0.0;
    for (int m = 0; m < n; m++) {
        g->weights[m] = w[m] / sum;
        sw += g->weights[m] * sin(g->X[3 * m + 2]);
    }
    for (int m = 0; m < n; m++)
        cw += g->weights[m] * cos(g->X[3 * m + 2]);
    g->yaw = atan2(sw, cw);
    double var = 0.0;
    for (int m = 0; m < n; m++) {
        double d = wrap(g->X[3 * m + 2] - g->yaw);
        var += g->weights[m] * (g->P[9 * m + 8] + d * d);
    }
    g->yaw_var = var;
    return 0;
}

int an_gsf_gps(an_gsf *g, an_state *s, double time, const double *v, double vel_std, double delay_s)
{
    int st = an_gsf_flush(g, s);
    if (st & AN_GSF_RENORM)
        return st | AN_GSF_FUSE_PENDING;
    return st | an_gsf_fuse(g, time, v, vel_std, delay_s);
}

void an_gsf_attitude(const an_gsf *g, double *q)
{
    const double *C0 = g->C0;
    double dyaw = wrap(g->yaw - yaw_of(C0)), c = cos(dyaw), s = sin(dyaw), C[9];
    for (int j = 0; j < 3; j++) {
        C[j] = c * C0[j] - s * C0[3 + j];
        C[3 + j] = s * C0[j] + c * C0[3 + j];
        C[6 + j] = C0[6 + j];
    }
    /* rotation.dcm_to_quat: Shepperd's method, the first largest candidate */
    double tr = C[0] + C[4] + C[8];
    double cands[4] = {tr, C[0], C[4], C[8]};
    int k = 0;
    for (int i = 1; i < 4; i++)
        if (cands[i] > cands[k])
            k = i;
    double r[4];
    if (k == 0) {
        double w = 0.5 * sqrt(1.0 + tr);
        r[0] = w;
        r[1] = (C[7] - C[5]) / (4.0 * w);
        r[2] = (C[2] - C[6]) / (4.0 * w);
        r[3] = (C[3] - C[1]) / (4.0 * w);
    } else if (k == 1) {
        double x = 0.5 * sqrt(1.0 + 2.0 * C[0] - tr);
        r[0] = (C[7] - C[5]) / (4.0 * x);
        r[1] = x;
        r[2] = (C[1] + C[3]) / (4.0 * x);
        r[3] = (C[2] + C[6]) / (4.0 * x);
    } else if (k == 2) {
        double y = 0.5 * sqrt(1.0 + 2.0 * C[4] - tr);
        r[0] = (C[2] - C[6]) / (4.0 * y);
        r[1] = (C[1] + C[3]) / (4.0 * y);
        r[2] = y;
        r[3] = (C[5] + C[7]) / (4.0 * y);
    } else {
        double z = 0.5 * sqrt(1.0 + 2.0 * C[8] - tr);
        r[0] = (C[3] - C[1]) / (4.0 * z);
        r[1] = (C[2] + C[6]) / (4.0 * z);
        r[2] = (C[5] + C[7]) / (4.0 * z);
        r[3] = z;
    }
    /* rotation.qnormalize */
    double nrm = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    if (r[0] < 0.0)
        nrm = -nrm;
    for (int i = 0; i < 4; i++)
        q[i] = r[i] / nrm;
}
