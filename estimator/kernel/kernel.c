/* alphanav's compiled per-epoch estimator kernel; see kernel.h. Each function names the Python function it
 * follows; expressions keep the reference's evaluation order (Python evaluates left to right), so that with
 * -ffp-contract=off the scalar results are the reference's bits. */
#include <math.h>
#include <string.h>

#include "kernel.h"

#define N 18
#define IDX(i, j) ((i) * N + (j))

/* ---------------------------------------------------------------- mechanization.py */

static void sum2(double *x, double *c, double inc) /* _sum2: Neumaier's compensated sum */
{
    double t = *x + inc;
    if (fabs(*x) >= fabs(inc))
        *c += (*x - t) + inc;
    else
        *c += (inc - t) + *x;
    double u = t + *c;
    *c = *c - (u - t);
    *x = u;
}

static void nom_move(double *nom, double d_lat, double d_lon, double d_h) /* Nominal.move */
{
    sum2(&nom[AN_LAT], &nom[AN_LAT_C], d_lat);
    sum2(&nom[AN_LON], &nom[AN_LON_C], d_lon);
    sum2(&nom[AN_H], &nom[AN_H_C], d_h);
}

static void cross(const double *a, const double *b, double *out)
{
    double o0 = a[1] * b[2] - a[2] * b[1];
    double o1 = a[2] * b[0] - a[0] * b[2];
    double o2 = a[0] * b[1] - a[1] * b[0];
    out[0] = o0, out[1] = o1, out[2] = o2;
}

static void qmul(const double *p, const double *q, double *out)
{
    double pw = p[0], px = p[1], py = p[2], pz = p[3];
    double qw = q[0], qx = q[1], qy = q[2], qz = q[3];
    out[0] = pw * qw - px * qx - py * qy - pz * qz;
    out[1] = pw * qx + px * qw + py * qz - pz * qy;
    out[2] = pw * qy - px * qz + py * qw + pz * qx;
    out[3] = pw * qz + px * qy - py * qx + pz * qw;
}

static void qexp(const double *phi, double *q)
{
    double a2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2];
    double c, s;
    if (a2 < 1e-8) {
        c = 1.0 - a2 / 8.0 + a2 * a2 / 384.0;
        s = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0;
    } else {
        double a = sqrt(a2);
        c = cos(0.5 * a);
        s = sin(0.5 * a) / a;
    }
    q[0] = c, q[1] = s * phi[0], q[2] = s * phi[1], q[3] = s * phi[2];
}

static void qnormalize(double *q)
{
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (q[0] < 0.0)
        n = -n;
    q[0] = q[0] / n, q[1] = q[1] / n, q[2] = q[2] / n, q[3] = q[3] / n;
}

static void qrotate(const double *q, const double *v, double *out)
{
    double w = q[0], x = q[1], y = q[2], z = q[3];
    double tx = 2.0 * (y * v[2] - z * v[1]);
    double ty = 2.0 * (z * v[0] - x * v[2]);
    double tz = 2.0 * (x * v[1] - y * v[0]);
    out[0] = v[0] + w * tx + (y * tz - z * ty);
    out[1] = v[1] + w * ty + (z * tx - x * tz);
    out[2] = v[2] + w * tz + (x * ty - y * tx);
}

static void radii(const an_state *s, double lat, double *r_m, double *r_n) /* earth.radii */
{
    double sn = sin(lat);
    double w2 = 1.0 - s->E2 * sn * sn;
    double w = sqrt(w2);
    *r_n = s->A / w;
    *r_m = s->A * (1.0 - s->E2) / (w2 * w);
}

static double gravity_magnitude(const an_state *s, double lat, double h) /* earth.gravity_magnitude */
{
    double s2 = pow(sin(lat), 2.0);
    double g0 = s->GAMMA_E * (1.0 + s->K_SOMIGLIANA * s2) / sqrt(1.0 - s->E2 * s2);
    return g0 * (1.0 - s->TWO_OVER_A * (1.0 + s->F + s->M - 2.0 * s->F * s2) * h + s->THREE_OVER_A2 * h * h);
}

static void frame_rates(const an_state *s, double lat, double h, const double *v, double *w_ie, double *w_en)
{
    double sn = sin(lat), c = cos(lat);
    double w2 = 1.0 - s->E2 * sn * sn;
    double wr = sqrt(w2);
    double r_n = s->A / wr;
    double r_m = s->A * (1.0 - s->E2) / (w2 * wr);
    w_ie[0] = s->OMEGA_IE * c, w_ie[1] = 0.0, w_ie[2] = -s->OMEGA_IE * sn;
    w_en[0] = v[1] / (r_n + h);
    w_en[1] = -v[0] / (r_m + h);
    w_en[2] = -v[1] * (sn / c) / (r_n + h);
}

static void velocity_and_position(const an_state *s, double *nom, const double *q0, const double *q1,
                                  const double *f0_b, const double *f1_b, double dt, const double *w_ie,
                                  const double *w_en)
{
    double fn0[3], fn1[3], c0[3], cm[3], vm[3], v1[3], wc[3], r_m, r_n, unused;
    qrotate(q0, f0_b, fn0);
    qrotate(q1, f1_b, fn1);
    double g = gravity_magnitude(s, nom[AN_LAT], nom[AN_H]);
    const double *v0 = &nom[AN_V];
    for (int i = 0; i < 3; i++)
        wc[i] = 2.0 * w_ie[i] + w_en[i];
    double a0 = 0.5 * (fn0[0] + fn1[0]);
    double a1 = 0.5 * (fn0[1] + fn1[1]);
    double a2 = 0.5 * (fn0[2] + fn1[2]) + g;
    cross(wc, v0, c0);
    double half = 0.5 * dt;
    vm[0] = v0[0] + (a0 - c0[0]) * half;
    vm[1] = v0[1] + (a1 - c0[1]) * half;
    vm[2] = v0[2] + (a2 - c0[2]) * half;
    cross(wc, vm, cm);
    v1[0] = v0[0] + (a0 - cm[0]) * dt;
    v1[1] = v0[1] + (a1 - cm[1]) * dt;
    v1[2] = v0[2] + (a2 - cm[2]) * dt;
    double vbn = 0.5 * (v0[0] + v1[0]), vbe = 0.5 * (v0[1] + v1[1]), vbd = 0.5 * (v0[2] + v1[2]);
    double d_h = -vbd * dt;
    double hm = nom[AN_H] + 0.5 * d_h;
    radii(s, nom[AN_LAT], &r_m, &unused);
    double d_lat = vbn * dt / (r_m + hm);
    double latm = nom[AN_LAT] + 0.5 * d_lat;
    radii(s, latm, &unused, &r_n);
    double d_lon = vbe * dt / ((r_n + hm) * cos(latm));
    nom_move(nom, d_lat, d_lon, d_h);
    nom[AN_V] = v1[0], nom[AN_V + 1] = v1[1], nom[AN_V + 2] = v1[2];
}

static void turn(double *nom, const double *phi_b, const double *w_in, double dt, double *q0, double *q1)
{
    double zeta[3] = {-w_in[0] * dt, -w_in[1] * dt, -w_in[2] * dt};
    double e1[4], e2[4], t[4];
    memcpy(q0, &nom[AN_Q], 4 * sizeof(double));
    qexp(phi_b, e2);
    qmul(q0, e2, t);
    qexp(zeta, e1);
    qmul(e1, t, q1);
    qnormalize(q1);
    memcpy(&nom[AN_Q], q1, 4 * sizeof(double));
}

void an_step_tins(const an_state *s, double *nom, const double *f0, const double *f1, const double *w0,
                  const double *w1, double dt)
{
    double w_ie[3], w_en[3], cn[3], phi[3], w_in[3], q0[4], q1[4];
    frame_rates(s, nom[AN_LAT], nom[AN_H], &nom[AN_V], w_ie, w_en);
    cross(w0, w1, cn);
    double k = dt * dt / 12.0;
    for (int i = 0; i < 3; i++)
        phi[i] = 0.5 * (w0[i] + w1[i]) * dt + cn[i] * k;
    for (int i = 0; i < 3; i++)
        w_in[i] = w_ie[i] + w_en[i];
    turn(nom, phi, w_in, dt, q0, q1);
    velocity_and_position(s, nom, q0, q1, f0, f1, dt, w_ie, w_en);
    nom[AN_W] = w1[0], nom[AN_W + 1] = w1[1], nom[AN_W + 2] = w1[2];
}

void an_step_ains(const an_state *s, double *nom, const double *f0, const double *f1, const double *a0,
                  const double *a1, double dt, const double *am, double dt_m)
{
    double w_ie[3], w_en[3], d1[3], c[3], b[3], w0[3], w1[3], cn[3], phi[3], w_in[3], q0[4], q1[4];
    frame_rates(s, nom[AN_LAT], nom[AN_H], &nom[AN_V], w_ie, w_en);
    memcpy(w0, &nom[AN_W], 3 * sizeof(double));
    double h = dt;
    for (int i = 0; i < 3; i++)
        d1[i] = (a1[i] - a0[i]) / h;
    if (am != NULL && dt_m > 0.0) {
        double k = 1.0 / (h + dt_m);
        for (int i = 0; i < 3; i++)
            c[i] = (d1[i] - (a0[i] - am[i]) / dt_m) * k;
    } else {
        c[0] = c[1] = c[2] = 0.0;
    }
    for (int i = 0; i < 3; i++)
        b[i] = d1[i] - c[i] * h;
    double h2 = h * h, h3 = h * h * h;
    for (int i = 0; i < 3; i++)
        w1[i] = w0[i] + a0[i] * h + b[i] * h2 / 2.0 + c[i] * h3 / 3.0;
    cross(w0, w1, cn);
    double k12 = h2 / 12.0;
    double h4 = h3 * h;
    for (int i = 0; i < 3; i++)
        phi[i] = w0[i] * h + a0[i] * h2 / 2.0 + b[i] * h3 / 6.0 + c[i] * h4 / 12.0 + cn[i] * k12;
    for (int i = 0; i < 3; i++)
        w_in[i] = w_ie[i] + w_en[i];
    turn(nom, phi, w_in, dt, q0, q1);
    velocity_and_position(s, nom, q0, q1, f0, f1, dt, w_ie, w_en);
    nom[AN_W] = w1[0], nom[AN_W + 1] = w1[1], nom[AN_W + 2] = w1[2];
}

/* ---------------------------------------------------------------- error_model.py */

static void radii_derivatives(const an_state *s, double lat, double *d_rm, double *d_rn)
{
    double sn = sin(lat), c = cos(lat);
    double w2 = 1.0 - s->E2 * sn * sn;
    *d_rn = s->A * s->E2 * sn * c / (w2 * sqrt(w2));
    *d_rm = 3.0 * s->A * (1.0 - s->E2) * s->E2 * sn * c / (w2 * w2 * sqrt(w2));
}

static void gravity_gradient(const an_state *s, double lat, double h, double *dg_dlat, double *dg_dh)
{
    double sn = sin(lat), c = cos(lat);
    double s2 = sn * sn;
    double w2 = 1.0 - s->E2 * s2;
    double K = s->K_SOMIGLIANA;
    double g0 = s->GAMMA_E * (1.0 + K * s2) / sqrt(w2);
    double dg0 = s->GAMMA_E * sn * c * (2.0 * K * w2 + s->E2 * (1.0 + K * s2)) / (w2 * sqrt(w2));
    double c1 = s->TWO_OVER_A * (1.0 + s->F + s->M - 2.0 * s->F * s2);
    double dc1 = s->TWO_OVER_A * (-4.0 * s->F * sn * c);
    double c2 = s->THREE_OVER_A2;
    double poly = 1.0 - c1 * h + c2 * h * h;
    *dg_dlat = dg0 * poly - g0 * dc1 * h;
    *dg_dh = g0 * (-c1 + 2.0 * c2 * h);
}

static void put_block(double *F, int r, int c, const double *v)
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            F[IDX(r + i, c + j)] = v[3 * i + j];
}

/* error_model.dynamics_matrix: F must hold zeros outside its blocks (as left by an earlier call) */
void an_dynamics(const an_state *s, const double *nom, const double *f, int mode, double *F)
{
    double lat = nom[AN_LAT], h = nom[AN_H];
    double vn = nom[AN_V], ve = nom[AN_V + 1], vd = nom[AN_V + 2];
    double sn = sin(lat), c = cos(lat);
    double t = sn / c;
    double w2 = 1.0 - s->E2 * sn * sn;
    double wr = sqrt(w2);
    double r_n = s->A / wr;
    double r_m = s->A * (1.0 - s->E2) / (w2 * wr);
    double rmh = r_m + h, rnh = r_n + h;
    double irm = 1.0 / rmh, irn = 1.0 / rnh;
    double d_rm, d_rn, dg_dlat, dg_dh;
    radii_derivatives(s, lat, &d_rm, &d_rn);
    gravity_gradient(s, lat, h, &dg_dlat, &dg_dh);
    double om = s->OMEGA_IE;
    double wie[3] = {om * c, 0.0, -om * sn};
    double wen[3] = {ve * irn, -vn * irm, -ve * t * irn};
    double win[3], wc[3];
    for (int i = 0; i < 3; i++) {
        win[i] = wie[i] + wen[i];
        wc[i] = 2.0 * wie[i] + wen[i];
    }
    double jp_n0 = -ve * d_rn * irn * irn * irm;
    double jp_n1 = vn * d_rm * irm * irm * irm;
    double jp_n2 = -ve * (irn / (c * c) - t * d_rn * irn * irn) * irm;
    double jp_d0 = ve * irn * irn;
    double jp_d1 = -vn * irm * irm;
    double jp_d2 = -ve * t * irn * irn;
    double wp_n0 = -om * sn * irm;
    double wp_n2 = -om * c * irm;
    double vm[3][3] = {
        {vd * irm, -ve * t * irn, 0.0},
        {0.0, vd * irn + vn * t * irn, 0.0},
        {vn * -irm, -ve * irn, 0.0},
    };
    double a2[3] = {2.0 * wp_n0 + jp_n0, jp_n1, 2.0 * wp_n2 + jp_n2};
    double a1[3] = {wp_n0 + jp_n0, jp_n1, wp_n2 + jp_n2};
    double d[3] = {jp_d0, jp_d1, jp_d2};
    double vxa_n[3] = {-vd * a2[1] + ve * a2[2], vd * a2[0] - vn * a2[2], -ve * a2[0] + vn * a2[1]};
    double vxa_d[3] = {-vd * d[1] + ve * d[2], vd * d[0] - vn * d[2], -ve * d[0] + vn * d[1]};
    const double *q = &nom[AN_Q];
    double qw = q[0], qx = q[1], qy = q[2], qz = q[3];
    double C[9] = {
        1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy),
        2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx),
        2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy),
    };
    double fn0 = C[0] * f[0] + C[1] * f[1] + C[2] * f[2];
    double fn1 = C[3] * f[0] + C[4] * f[1] + C[5] * f[2];
    double fn2 = C[6] * f[0] + C[7] * f[1] + C[8] * f[2];
    double b_rr[9] = {
        -vm[0][0], wen[2] - vm[0][1], -wen[1] - vm[0][2],
        -wen[2] - vm[1][0], -vm[1][1], wen[0] - vm[1][2],
        wen[1] - vm[2][0], -wen[0] - vm[2][1], -vm[2][2],
    };
    double b_i[9] = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
    double b_vr[9] = {
        vxa_n[0], 0.0, vxa_d[0],
        vxa_n[1], 0.0, vxa_d[1],
        vxa_n[2] + dg_dlat * irm, 0.0, vxa_d[2] - dg_dh,
    };
    double b_vv[9] = {
        vm[0][0], wc[2] + vm[0][1], -wc[1] + vm[0][2],
        -wc[2] + vm[1][0], vm[1][1], wc[0] + vm[1][2],
        wc[1] + vm[2][0], -wc[0] + vm[2][1], vm[2][2],
    };
    double b_ve[9] = {0.0, fn2, -fn1, -fn2, 0.0, fn0, fn1, -fn0, 0.0};
    double b_vba[9], b_minus_i[9];
    for (int i = 0; i < 9; i++) {
        b_vba[i] = -C[i];
        b_minus_i[i] = -b_i[i];
    }
    double b_er[9] = {-a1[0], 0.0, -jp_d0, -a1[1], 0.0, -jp_d1, -a1[2], 0.0, -jp_d2};
    double b_ev[9] = {0.0, -irn, 0.0, irm, 0.0, 0.0, 0.0, t * irn, 0.0};
    double b_ee[9] = {0.0, win[2], -win[1], -win[2], 0.0, win[0], win[1], -win[0], 0.0};
    put_block(F, 0, 0, b_rr);
    put_block(F, 0, 3, b_i);
    put_block(F, 3, 0, b_vr);
    put_block(F, 3, 3, b_vv);
    put_block(F, 3, 6, b_ve);
    put_block(F, 3, 12, b_vba);
    put_block(F, 6, 0, b_er);
    put_block(F, 6, 3, b_ev);
    put_block(F, 6, 6, b_ee);
    put_block(F, 6, 9, C);
    if (mode != AN_TINS) {
        /* _MINUS_I of the reference is the literal list of -1.0 and 0.0 (no negated zeros) */
        for (int i = 0; i < 9; i++)
            b_minus_i[i] = (i % 4 == 0) ? -1.0 : 0.0;
        put_block(F, 9, 15, b_minus_i);
    }
}

/* ---------------------------------------------------------------- kalman.py */

/* error_model.discretize_fast + CovarianceFilter.predict_diagonal_noise: Phi = I + F dt + (F dt)^2 / 2,
 * P <- Phi P Phi^T + diag(q_c dt). The products skip the zeros of the sparse F and Phi (about 70 % and 45 %
 * of their entries); the result is formed on the lower triangle and mirrored, so it is exactly symmetric.
 *
 * Every element of a product is the sum of its nonzero terms from +0.0, in ascending k: a skipped zero term
 * (a * 0 = +-0) cannot change such a sum when both factors are finite (a partial sum from +0.0 is never -0.0),
 * so skipping the zeros of either factor gives the same bits. The last product, M Phi^T, skips Phi's zeros
 * (column by column of the lower triangle, over Phi's nonzeros of that row) when M is finite, and otherwise M's
 * zeros (inf * 0 is NaN, which the covariance check must see) as it always did. */
/* Two doubles as one vector (GCC's vector extension: SSE2 on x86_64, NEON on aarch64), for the covariance
 * products' row sums: element-wise IEEE multiplies and adds, the same bits as the scalar loop (no contraction
 * with -ffp-contract=off), without relying on the auto-vectorizer (which left these loops scalar). */
typedef double v2d __attribute__((vector_size(16)));
#define NV (N / 2)

static inline v2d v_load(const double *p)
{
    v2d v;
    memcpy(&v, p, sizeof(v));
    return v;
}

/* out[j] = sum over m < n of a[k_m] * X[k_m][j] (a_first) or X[k_m][j] * a[k_m], from +0.0, m ascending */
static inline void row_sum(double *out, const double *a, const double *X, const int *ks, int n, int a_first)
{
    v2d r[NV];
    for (int v = 0; v < NV; v++)
        r[v] = (v2d){0.0, 0.0};
    for (int m = 0; m < n; m++) {
        int k = ks[m];
        v2d av = {a[k], a[k]};
        const double *x = &X[IDX(k, 0)];
        if (a_first)
            for (int v = 0; v < NV; v++)
                r[v] += av * v_load(&x[2 * v]);
        else
            for (int v = 0; v < NV; v++)
                r[v] += v_load(&x[2 * v]) * av;
    }
    memcpy(out, r, sizeof(r));
}

/* The columns each row may hold nonzeros in, ascending: F's blocks as an_dynamics writes them (every mode's; it
 * writes nothing else, so the rest of F_ stays zero), and those of Phi = I + F dt + (F dt)^2 / 2 that follow from
 * them. They hold when F dt is finite (inf * 0 spreads NaN anywhere); the nonzero scans look only there then, which
 * finds the same nonzeros as a scan of every element. */
struct pattern {
    int n;
    int k[N];
};
static const struct pattern F_STRUCTURE[N] = {
    {6, {0, 1, 2, 3, 4, 5}},
    {6, {0, 1, 2, 3, 4, 5}},
    {6, {0, 1, 2, 3, 4, 5}},
    {12, {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 14}},
    {12, {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 14}},
    {12, {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 14}},
    {12, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}},
    {12, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}},
    {12, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}},
    {3, {15, 16, 17}},
    {3, {15, 16, 17}},
    {3, {15, 16, 17}},
    {0, {}},
    {0, {}},
    {0, {}},
    {0, {}},
    {0, {}},
    {0, {}},
};
static const struct pattern PHI_STRUCTURE[N] = {
    {12, {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 14}},
    {12, {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 14}},
    {12, {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 14}},
    {15, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14}},
    {15, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14}},
    {15, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14}},
    {18, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17}},
    {18, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17}},
    {18, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17}},
    {4, {9, 15, 16, 17}},
    {4, {10, 15, 16, 17}},
    {4, {11, 15, 16, 17}},
    {1, {12}},
    {1, {13}},
    {1, {14}},
    {1, {15}},
    {1, {16}},
    {1, {17}},
};

/* the positions of the nonzeros (NaN included) of an N x N matrix's rows, ascending, looked for where `where`
 * allows them (NULL: everywhere); branch-free */
static void nonzeros(const double *A, const struct pattern *where, int nz_n[N], int nz_k[N][N])
{
    for (int i = 0; i < N; i++) {
        int n = 0;
        if (where == NULL) {
            for (int k = 0; k < N; k++) {
                nz_k[i][n] = k;
                n += A[IDX(i, k)] != 0.0;
            }
        } else {
            for (int m = 0; m < where[i].n; m++) {
                int k = where[i].k[m];
                nz_k[i][n] = k;
                n += A[IDX(i, k)] != 0.0;
            }
        }
        nz_n[i] = n;
    }
}

void an_predict(an_state *s, double dt)
{
    double *Fdt = s->T1, *Phi = s->Phi, *P = s->P;
    double M[N * N], row[N];
    int nz_n[N], nz_k[N][N];
    double fin_f[N] = {0}; /* stay 0 while F dt is finite */
    for (int i = 0; i < N; i++)
        for (int j = 0; j < N; j++) {
            double v = s->F_[IDX(i, j)] * dt;
            Fdt[IDX(i, j)] = v;
            fin_f[j] += v - v;
        }
    double finite_f = 0.0;
    for (int j = 0; j < N; j++)
        finite_f += fin_f[j];
    /* F dt's nonzeros within F's blocks; Phi's within the pattern that follows (everywhere when F dt is not
     * finite, as the scans always looked: inf * 0 is NaN) */
    nonzeros(Fdt, finite_f == 0.0 ? F_STRUCTURE : NULL, nz_n, nz_k);
    for (int i = 0; i < N; i++) {
        row_sum(row, &Fdt[IDX(i, 0)], Fdt, nz_k[i], nz_n[i], 1);
        for (int j = 0; j < N; j++)
            Phi[IDX(i, j)] = row[j] * 0.5 + Fdt[IDX(i, j)];
        Phi[IDX(i, i)] += 1.0;
    }
    /* M = Phi P, over Phi's nonzeros (kept for the last product) */
    nonzeros(Phi, finite_f == 0.0 ? PHI_STRUCTURE : NULL, nz_n, nz_k);
    double fin[N] = {0}; /* stay 0 while every element of M is finite (x - x is NaN for inf and NaN) */
    for (int i = 0; i < N; i++) {
        row_sum(&M[IDX(i, 0)], &Phi[IDX(i, 0)], P, nz_k[i], nz_n[i], 1);
        for (int j = 0; j < N; j++)
            fin[j] += M[IDX(i, j)] - M[IDX(i, j)];
    }
    double finite = 0.0;
    for (int j = 0; j < N; j++)
        finite += fin[j];
    if (finite == 0.0) {
        /* P[i][j] = sum over Phi's nonzeros k of row j of M[i][k] Phi[j][k]: column j at once from M's columns
         * (M transposed: contiguous in i), all N rows, the lower triangle kept */
        double MT[N * N];
        for (int i = 0; i < N; i++)
            for (int k = 0; k < N; k++)
                MT[IDX(k, i)] = M[IDX(i, k)];
        for (int j = 0; j < N; j++) {
            row_sum(row, &Phi[IDX(j, 0)], MT, nz_k[j], nz_n[j], 0);
            for (int i = j; i < N; i++)
                P[IDX(i, j)] = row[i];
        }
    } else {
        /* P = M Phi^T, row by row as sums of rows of Phi^T (M's zeros skipped), on the lower triangle */
        double PhiT[N * N];
        for (int i = 0; i < N; i++)
            for (int j = 0; j < N; j++)
                PhiT[IDX(j, i)] = Phi[IDX(i, j)];
        for (int i = 0; i < N; i++) {
            double r[N] = {0};
            for (int k = 0; k < N; k++) {
                double a = M[IDX(i, k)];
                if (a == 0.0)
                    continue;
                for (int j = 0; j <= i; j++)
                    r[j] += a * PhiT[IDX(k, j)];
            }
            for (int j = 0; j <= i; j++)
                P[IDX(i, j)] = r[j];
        }
    }
    for (int i = 0; i < N; i++) {
        P[IDX(i, i)] += s->q_c[i] * dt;
        for (int j = 0; j < i; j++)
            P[IDX(j, i)] = P[IDX(i, j)];
    }
}

/* CovarianceFilter.check without the repair: symmetrize; 1 when a variance is negative, non-finite or beyond
 * its bound (the caller repairs: the eigen-decomposition stays in numpy) */
int an_check(an_state *s)
{
    double *P = s->P;
    for (int i = 0; i < N; i++)
        for (int j = 0; j < i; j++) {
            double m = (P[IDX(i, j)] + P[IDX(j, i)]) * 0.5;
            P[IDX(i, j)] = P[IDX(j, i)] = m;
        }
    for (int i = 0; i < N; i++) {
        double d = P[IDX(i, i)];
        if (!(d >= 0.0) || !(d <= s->max_var[i]))
            return 1;
    }
    return 0;
}

/* kalman.spd_inverse for 3x3: from the lower triangle; 0 when S is not positive definite */
static int spd_inverse3(const double *S, double *Si)
{
    double a00 = S[0], a10 = S[3], a11 = S[4], a20 = S[6], a21 = S[7], a22 = S[8];
    if (!(a00 > 0.0))
        return 0;
    double l00 = sqrt(a00);
    double l10 = a10 / l00, l20 = a20 / l00;
    double d11 = a11 - l10 * l10;
    if (!(d11 > 0.0))
        return 0;
    double l11 = sqrt(d11);
    double l21 = (a21 - l20 * l10) / l11;
    double d22 = a22 - l20 * l20 - l21 * l21;
    if (!(d22 > 0.0))
        return 0;
    double l22 = sqrt(d22);
    double m00 = 1.0 / l00, m11 = 1.0 / l11, m22 = 1.0 / l22;
    double m10 = -l10 * m00 * m11;
    double m21 = -l21 * m11 * m22;
    double m20 = -(l20 * m00 + l21 * m10) * m22;
    double s00 = m00 * m00 + m10 * m10 + m20 * m20;
    double s01 = m10 * m11 + m20 * m21;
    double s02 = m20 * m22;
    double s11 = m11 * m11 + m21 * m21;
    double s12 = m21 * m22;
    double s22 = m22 * m22;
    Si[0] = s00, Si[1] = s01, Si[2] = s02;
    Si[3] = s01, Si[4] = s11, Si[5] = s12;
    Si[6] = s02, Si[7] = s12, Si[8] = s22;
    return 1;
}

/* The Joseph form multiplied out as the reference: P[i][j] - (K B^T)[i][j] - (K B^T)[j][i] + (K S K^T)[i][j],
 * each product a sum over its three terms in order; two j at a time (v2d: the same bits as the scalar loop) from
 * B, K and KS transposed. */
static void joseph(double *P, double B[N][3], double K[N][3], double KS[N][3])
{
    double BT[3][N], KT[3][N];
    for (int j = 0; j < N; j++)
        for (int c = 0; c < 3; c++) {
            BT[c][j] = B[j][c];
            KT[c][j] = K[j][c];
        }
    for (int i = 0; i < N; i++) {
        v2d k0 = {K[i][0], K[i][0]}, k1 = {K[i][1], K[i][1]}, k2 = {K[i][2], K[i][2]};
        v2d b0 = {B[i][0], B[i][0]}, b1 = {B[i][1], B[i][1]}, b2 = {B[i][2], B[i][2]};
        v2d s0 = {KS[i][0], KS[i][0]}, s1 = {KS[i][1], KS[i][1]}, s2 = {KS[i][2], KS[i][2]};
        double *p = &P[IDX(i, 0)];
        for (int j = 0; j < N; j += 2) {
            v2d bt0 = v_load(&BT[0][j]), bt1 = v_load(&BT[1][j]), bt2 = v_load(&BT[2][j]);
            v2d kt0 = v_load(&KT[0][j]), kt1 = v_load(&KT[1][j]), kt2 = v_load(&KT[2][j]);
            v2d kbt_ij = k0 * bt0 + k1 * bt1 + k2 * bt2;
            v2d kbt_ji = kt0 * b0 + kt1 * b1 + kt2 * b2;
            v2d ksk = s0 * kt0 + s1 * kt1 + s2 * kt2;
            v2d r = v_load(&p[j]) - kbt_ij - kbt_ji + ksk;
            memcpy(&p[j], &r, sizeof(r));
        }
    }
}

/* CovarianceFilter.update for the rate block (H selects DOMEGA, R = r I), Joseph form multiplied out as the
 * reference: P - K B^T - B K^T + K S K^T. Fills s->S, s->nis, s->ratio; returns AN_GYRO_S and AN_GYRO_ACCEPTED
 * bits; dx (18) is written when accepted. */
int an_update_rate(an_state *s, const double *z, double r, double threshold, double *dx)
{
    const int o = 9;
    double *P = s->P, B[N][3], K[N][3], KS[N][3], Si[9], w[3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            s->S[3 * i + j] = P[IDX(o + i, o + j)] + (i == j ? r : 0.0);
    s->z[0] = z[0], s->z[1] = z[1], s->z[2] = z[2];
    if (!spd_inverse3(s->S, Si)) {
        s->nis = s->ratio = INFINITY;
        return 0;
    }
    for (int i = 0; i < 3; i++)
        w[i] = Si[3 * i] * z[0] + Si[3 * i + 1] * z[1] + Si[3 * i + 2] * z[2];
    s->nis = z[0] * w[0] + z[1] * w[1] + z[2] * w[2];
    s->ratio = s->nis / threshold;
    if (!(s->ratio <= 1.0))
        return AN_GYRO_S;
    for (int i = 0; i < N; i++)
        for (int j = 0; j < 3; j++)
            B[i][j] = P[IDX(i, o + j)];
    for (int i = 0; i < N; i++)
        for (int j = 0; j < 3; j++) {
            K[i][j] = B[i][0] * Si[j] + B[i][1] * Si[3 + j] + B[i][2] * Si[6 + j];
        }
    for (int i = 0; i < N; i++)
        for (int j = 0; j < 3; j++)
            KS[i][j] = K[i][0] * s->S[j] + K[i][1] * s->S[3 + j] + K[i][2] * s->S[6 + j];
    joseph(P, B, K, KS);
    for (int i = 0; i < N; i++)
        dx[i] = B[i][0] * w[0] + B[i][1] * w[1] + B[i][2] * w[2];
    return AN_GYRO_S | AN_GYRO_ACCEPTED;
}

/* CovarianceFilter.update for a general 3-row H (18 columns, row major) and R (3x3): B = P H^T, S = H B + R, the
 * Joseph form multiplied out as the reference. Fills s->S, s->z, s->nis, s->ratio; returns AN_GYRO_S (S positive
 * definite) and AN_GYRO_ACCEPTED bits; dx (18) is written when accepted. */
int an_update3(an_state *s, const double *H, const double *z, const double *R, double threshold, double *dx)
{
    double *P = s->P, B[N][3], K[N][3], KS[N][3], Si[9], w[3];
    for (int i = 0; i < N; i++)
        for (int j = 0; j < 3; j++) {
            double acc = 0.0;
            for (int k = 0; k < N; k++)
                acc += P[IDX(i, k)] * H[j * N + k];
            B[i][j] = acc;
        }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double acc = 0.0;
            for (int k = 0; k < N; k++)
                acc += H[i * N + k] * B[k][j];
            s->S[3 * i + j] = acc + R[3 * i + j];
        }
    s->z[0] = z[0], s->z[1] = z[1], s->z[2] = z[2];
    if (!spd_inverse3(s->S, Si)) {
        s->nis = s->ratio = INFINITY;
        return 0;
    }
    for (int i = 0; i < 3; i++)
        w[i] = Si[3 * i] * z[0] + Si[3 * i + 1] * z[1] + Si[3 * i + 2] * z[2];
    s->nis = z[0] * w[0] + z[1] * w[1] + z[2] * w[2];
    s->ratio = s->nis / threshold;
    if (!(s->ratio <= 1.0))
        return AN_GYRO_S;
    for (int i = 0; i < N; i++)
        for (int j = 0; j < 3; j++)
            K[i][j] = B[i][0] * Si[j] + B[i][1] * Si[3 + j] + B[i][2] * Si[6 + j];
    for (int i = 0; i < N; i++)
        for (int j = 0; j < 3; j++)
            KS[i][j] = K[i][0] * s->S[j] + K[i][1] * s->S[3 + j] + K[i][2] * s->S[6 + j];
    joseph(P, B, K, KS);
    for (int i = 0; i < N; i++)
        dx[i] = B[i][0] * w[0] + B[i][1] * w[1] + B[i][2] * w[2];
    return AN_GYRO_S | AN_GYRO_ACCEPTED;
}

/* Estimator._correct: feed the estimated error back into the solution (closed loop) */
void an_correct(an_state *s, const double *d)
{
    double *nom = s->nom, r_m, r_n;
    radii(s, nom[AN_LAT], &r_m, &r_n);
    nom_move(nom, -d[0] / (r_m + nom[AN_H]), -d[1] / ((r_n + nom[AN_H]) * cos(nom[AN_LAT])), d[2]);
    for (int i = 0; i < 3; i++)
        nom[AN_V + i] = nom[AN_V + i] - d[3 + i];
    double eps[3] = {d[6], d[7], d[8]}, meps[3] = {-eps[0], -eps[1], -eps[2]}, e[4], q[4];
    qexp(meps, e);
    qmul(e, &nom[AN_Q], q);
    qnormalize(q);
    memcpy(&nom[AN_Q], q, sizeof(q));
    for (int i = 0; i < 3; i++)
        nom[AN_W + i] = nom[AN_W + i] - d[9 + i];
    if (s->mode == AN_TINS)
        for (int i = 0; i < 3; i++)
            s->b_g[i] = s->b_g[i] + d[9 + i];
    else
        for (int i = 0; i < 3; i++)
            s->b_alpha[i] = s->b_alpha[i] - d[15 + i];
    for (int i = 0; i < 3; i++)
        s->b_a[i] = s->b_a[i] - d[12 + i];
    double m = fabs(eps[0]);
    if (fabs(eps[1]) > m)
        m = fabs(eps[1]);
    if (fabs(eps[2]) > m)
        m = fabs(eps[2]);
    if (m < 1e-6)
        return;
    double e0 = 0.5 * eps[0], e1 = 0.5 * eps[1], e2 = 0.5 * eps[2];
    double G[3][3] = {{1.0, e2, -e1}, {-e2, 1.0, e0}, {e1, -e0, 1.0}};
    double *P = s->P, rows[3][N];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < N; j++)
            rows[i][j] = G[i][0] * P[IDX(6, j)] + G[i][1] * P[IDX(7, j)] + G[i][2] * P[IDX(8, j)];
    memcpy(&P[IDX(6, 0)], rows, sizeof(rows));
    for (int i = 0; i < N; i++) {
        double p6 = P[IDX(i, 6)], p7 = P[IDX(i, 7)], p8 = P[IDX(i, 8)];
        for (int j = 0; j < 3; j++)
            P[IDX(i, 6 + j)] = p6 * G[j][0] + p7 * G[j][1] + p8 * G[j][2];
    }
}

/* an_correct, then Estimator._watch_unmodelled_gyro_bias's sum (watch_on): the attitude correction in body axes
 * at the corrected attitude, into eps_sum_b (the caller ends the watch's windows) */
void an_correct_watched(an_state *s, const double *d)
{
    an_correct(s, d);
    if (s->watch_on) {
        const double *q = &s->nom[AN_Q];
        double qc[4] = {q[0], -q[1], -q[2], -q[3]}, e_b[3];
        qrotate(qc, &d[6], e_b);
        for (int i = 0; i < 3; i++)
            s->eps_sum_b[i] += e_b[i];
    }
}

/* the std of Estimator._emit: sqrt(max(diag(P), 0)) as numpy's maximum (NaN stays NaN) */
void an_sigmas(an_state *s)
{
    for (int i = 0; i < N; i++) {
        double d = s->P[IDX(i, i)];
        s->std[i] = sqrt((d >= 0.0 || d != d) ? d : 0.0);
    }
}

/* Estimator._solution_finite */
int an_solution_ok(const an_state *s)
{
    const double *n = s->nom, *v = &s->nom[AN_V], *w = &s->nom[AN_W], *q = &s->nom[AN_Q];
    return isfinite(n[AN_LAT] + n[AN_LON] + n[AN_H]) && isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]) &&
           isfinite(w[0]) && isfinite(w[1]) && isfinite(w[2]) && isfinite(q[0]) && isfinite(q[1]) &&
           isfinite(q[2]) && isfinite(q[3]) && v[0] * v[0] + v[1] * v[1] + v[2] * v[2] <= s->max_speed2 &&
           fabs(n[AN_H]) <= s->max_abs_height;
}

/* ---------------------------------------------------------------- measurements.py (GPS) */

static void skew(const double *v, double *S) /* measurements._skew, row major */
{
    S[0] = 0.0, S[1] = -v[2], S[2] = v[1];
    S[3] = v[2], S[4] = 0.0, S[5] = -v[0];
    S[6] = -v[1], S[7] = v[0], S[8] = 0.0;
}

static void mat3(const double *A, const double *B, double *C) /* C = A B, 3x3 row major */
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            C[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
}

static void put_h(double *H, int col, const double *block) /* H[:, col:col+3] = block */
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            H[i * N + col + j] = block[3 * i + j];
}

void an_accel_n(const an_state *s, double *out) /* Estimator._acceleration_n */
{
    const double *nom = s->nom;
    double fb[3], fn[3], w_ie[3], w_en[3], wc[3], cor[3];
    for (int i = 0; i < 3; i++)
        fb[i] = s->f_prev[i] - s->b_a[i];
    qrotate(&nom[AN_Q], fb, fn);
    frame_rates(s, nom[AN_LAT], nom[AN_H], &nom[AN_V], w_ie, w_en);
    for (int i = 0; i < 3; i++)
        wc[i] = 2.0 * w_ie[i] + w_en[i];
    cross(wc, &nom[AN_V], cor);
    double g = gravity_magnitude(s, nom[AN_LAT], nom[AN_H]);
    out[0] = fn[0] - cor[0], out[1] = fn[1] - cor[1], out[2] = fn[2] + g - cor[2];
}

void an_gps_position(const an_state *s, const double *fix, const double *lever_b, double delay, const double *accel_n,
                     double *z, double *H, double *R) /* measurements.gps_position */
{
    const double *nom = s->nom, *v = &s->nom[AN_V];
    double r_m, r_n, lever_n[3], back[3], S[9];
    radii(s, nom[AN_LAT], &r_m, &r_n);
    qrotate(&nom[AN_Q], lever_b, lever_n);
    double hd2 = 0.5 * delay * delay;
    for (int i = 0; i < 3; i++)
        back[i] = -v[i] * delay + accel_n[i] * hd2;
    double lat = nom[AN_LAT], h = nom[AN_H];
    double dn = (lat - fix[0]) * (r_m + h) + lever_n[0] + back[0];
    double de = remainder(nom[AN_LON] - fix[1], 2.0 * 3.141592653589793) * (r_n + h) * cos(lat);
    de += lever_n[1] + back[1];
    double dd = -(h - fix[2]) + lever_n[2] + back[2];
    z[0] = dn, z[1] = de, z[2] = dd;
    memset(H, 0, 3 * N * sizeof(double));
    for (int i = 0; i < 3; i++)
        H[i * N + i] = 1.0;
    skew(lever_n, S);
    for (int i = 0; i < 9; i++)
        S[i] = -S[i];
    put_h(H, 6, S);
    double var_ne = fix[3] * fix[3];
    memset(R, 0, 9 * sizeof(double));
    R[0] = var_ne, R[4] = var_ne, R[8] = fix[4] * fix[4];
}

void an_gps_velocity(const an_state *s, const double *lever, const double *vf, double vel_std, double delay,
                     const double *accel_n, double *z, double *H, double *R) /* measurements.gps_velocity */
{
    const double *nom = s->nom, *v = &s->nom[AN_V], *q = &s->nom[AN_Q];
    double w_ie[3], w_en[3], w_in[3], lever_n[3], wxl[3], rel_ib[3], rel_in[3], r_m, r_n;
    frame_rates(s, nom[AN_LAT], nom[AN_H], v, w_ie, w_en);
    radii(s, nom[AN_LAT], &r_m, &r_n); /* the radii frame_rates returns in the reference (same expressions) */
    for (int i = 0; i < 3; i++)
        w_in[i] = w_ie[i] + w_en[i];
    qrotate(q, lever, lever_n);
    cross(&nom[AN_W], lever, wxl);
    qrotate(q, wxl, rel_ib);
    cross(w_in, lever_n, rel_in);
    for (int i = 0; i < 3; i++)
        z[i] = v[i] + rel_ib[i] - rel_in[i] - accel_n[i] * delay - vf[i];
    double qw = q[0], qx = q[1], qy = q[2], qz = q[3];
    double C[9] = {
        1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
        2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
        2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy),
    };
    double irm = 1.0 / (r_m + nom[AN_H]), irn = 1.0 / (r_n + nom[AN_H]);
    double Jv[9] = {0.0, irn, 0.0, -irm, 0.0, 0.0, 0.0, -tan(nom[AN_LAT]) * irn, 0.0};
    double L[9], T[9], B[9], Sw[9], Sl[9], Sr[9], mC[9];
    skew(lever_n, L);
    memset(H, 0, 3 * N * sizeof(double));
    mat3(L, Jv, T); /* I + L J_v */
    for (int i = 0; i < 9; i++)
        B[i] = (i % 4 == 0 ? 1.0 : 0.0) + T[i];
    put_h(H, 3, B);
    skew(rel_ib, Sr); /* -[rel_ib x] + [w_in x] L */
    skew(w_in, Sw);
    mat3(Sw, L, T);
    for (int i = 0; i < 9; i++)
        B[i] = -Sr[i] + T[i];
    put_h(H, 6, B);
    skew(lever, Sl); /* -C_nb [l_b x] */
    for (int i = 0; i < 9; i++)
        mC[i] = -C[i];
    mat3(mC, Sl, B);
    put_h(H, 9, B);
    double var = vel_std * vel_std;
    memset(R, 0, 9 * sizeof(double));
    R[0] = var, R[4] = var, R[8] = var;
}

/* One GPS position (velocity) update in one call: the model of an_gps_position (an_gps_velocity) into z, H, R
 * (the caller keeps z in its records), an_update3 with it and, when accepted, an_correct_watched; returns
 * an_update3's bits, its results in s->S, s->nis, s->ratio, s->dx (KernelPath.fuse_gps) */
int an_fuse_gps_position(an_state *s, const double *fix, const double *lever_b, double delay, const double *accel_n,
                         double threshold, double *z, double *H, double *R)
{
    an_gps_position(s, fix, lever_b, delay, accel_n, z, H, R);
    int st = an_update3(s, H, z, R, threshold, s->dx);
    if (st & AN_GYRO_ACCEPTED)
        an_correct_watched(s, s->dx);
    return st;
}

int an_fuse_gps_velocity(an_state *s, const double *lever_b, const double *v_fix, double vel_std, double delay,
                         const double *accel_n, double threshold, double *z, double *H, double *R)
{
    an_gps_velocity(s, lever_b, v_fix, vel_std, delay, accel_n, z, H, R);
    int st = an_update3(s, H, z, R, threshold, s->dx);
    if (st & AN_GYRO_ACCEPTED)
        an_correct_watched(s, s->dx);
    return st;
}

/* ---------------------------------------------------------------- navigator.py */

static int relearn(an_state *s) /* Estimator._relearn_angular_accel_bias */
{
    double *P = s->P;
    for (int i = 0; i < N; i++)
        for (int j = 15; j < 18; j++)
            P[IDX(i, j)] = P[IDX(j, i)] = 0.0;
    for (int j = 15; j < 18; j++)
        P[IDX(j, j)] = s->relearn_var;
    s->innov_mean[0] = s->innov_mean[1] = s->innov_mean[2] = 0.0;
    s->watch_rest_until = s->t_gyro + s->gyro_bias_watch_s;
    s->relearns += 1;
    return AN_RELEARN;
}

static int watch_gyro_bias(an_state *s) /* Estimator._watch_gyro_bias with s->z and s->S */
{
    if (s->gyro_bias_alarm <= 0.0)
        return 0;
    double a = s->watch_gain;
    for (int i = 0; i < 3; i++)
        s->innov_mean[i] += a * (s->z[i] / sqrt(s->S[4 * i]) - s->innov_mean[i]);
    if (s->t_gyro < s->watch_rest_until)
        return 0;
    double m = fabs(s->innov_mean[0]);
    if (fabs(s->innov_mean[1]) > m)
        m = fabs(s->innov_mean[1]);
    if (fabs(s->innov_mean[2]) > m)
        m = fabs(s->innov_mean[2]);
    return m > s->gyro_bias_alarm ? relearn(s) : 0;
}

static int reset_to_gyro(an_state *s, const double *omega_raw, double t) /* Estimator._reset_to_gyro */
{
    double *P = s->P;
    for (int i = 0; i < 3; i++)
        s->nom[AN_W + i] = omega_raw[i];
    s->gyro_sum[0] = s->gyro_sum[1] = s->gyro_sum[2] = 0.0;
    s->gyro_n = 0;
    s->gyro_w2 = 0.0;
    for (int i = 0; i < N; i++)
        for (int j = 9; j < 12; j++)
            P[IDX(i, j)] = P[IDX(j, i)] = 0.0;
    for (int j = 9; j < 12; j++)
        P[IDX(j, j)] = s->r_gyro;
    int st = AN_GYRO_RESET | relearn(s);
    s->t_gyro_accepted = t;
    return st;
}

int an_gyro(an_state *s, const double *omega_raw, double t) /* Estimator._gyro_update */
{
    s->relearns = 0;
    s->t_gyro = t;
    const double *w = &s->nom[AN_W];
    for (int i = 0; i < 3; i++)
        s->gyro_sum[i] += w[i] - omega_raw[i];
    s->gyro_n += 1;
    int n = s->gyro_n;
    if (s->k_sf2 > 0.0)
        s->gyro_w2 += omega_raw[0] * omega_raw[0] + omega_raw[1] * omega_raw[1] + omega_raw[2] * omega_raw[2];
    if (n < s->gyro_update_decimation)
        return 0;
    double z[3] = {s->gyro_sum[0] / n, s->gyro_sum[1] / n, s->gyro_sum[2] / n};
    double r = s->r_gyro / n;
    if (s->k_sf2 > 0.0) /* the scale-factor error is the same in every sample of the mean: not divided by n */
        r = r + s->k_sf2 * s->gyro_w2 / n;
    s->gyro_sum[0] = s->gyro_sum[1] = s->gyro_sum[2] = 0.0;
    s->gyro_n = 0;
    s->gyro_w2 = 0.0;
    int st = AN_GYRO_FUSED | an_update_rate(s, z, r, s->thr_gyro, s->dx);
    if (st & AN_GYRO_ACCEPTED)
        an_correct_watched(s, s->dx);
    if (st & AN_GYRO_S)
        st |= watch_gyro_bias(s);
    if (st & AN_GYRO_ACCEPTED)
        s->t_gyro_accepted = t;
    else if (t - s->t_gyro_accepted > s->gyro_reset_after_s)
        st |= reset_to_gyro(s, omega_raw, t);
    return st;
}

int an_epoch_finish(an_state *s, double t, const double *gyro_raw)
{
    int st = 0;
    if (!an_solution_ok(s)) {
        an_sigmas(s);
        return AN_NOT_FINITE;
    }
    if (gyro_raw != NULL)
        st |= an_gyro(s, gyro_raw, t);
    an_sigmas(s);
    return st;
}

/* Estimator._integrate from the bias correction on (the caller settles held inputs and the first step) */
int an_epoch(an_state *s, double t, const double *f_raw, const double *drive_raw, const double *gyro_raw,
             int held)
{
    double dt = t - s->t, f0[3], f1[3], d0[3], d1[3], dm[3];
    s->relearns = 0;
    for (int i = 0; i < 3; i++) {
        f0[i] = s->f_prev[i] - s->b_a[i];
        f1[i] = f_raw[i] - s->b_a[i];
    }
    if (s->mode == AN_TINS) {
        for (int i = 0; i < 3; i++) {
            d0[i] = s->drive_prev[i] - s->b_g[i];
            d1[i] = drive_raw[i] - s->b_g[i];
        }
        an_step_tins(s, s->nom, f0, f1, d0, d1, dt);
        for (int i = 0; i < 3; i++)
            s->alpha_out[i] = (d1[i] - d0[i]) / dt;
    } else {
        for (int i = 0; i < 3; i++) {
            d0[i] = s->drive_prev[i] - s->b_alpha[i];
            d1[i] = drive_raw[i] - s->b_alpha[i];
            dm[i] = s->drive_prev2[i] - s->b_alpha[i];
        }
        an_step_ains(s, s->nom, f0, f1, d0, d1, dt, s->has_prev2 ? dm : NULL, s->dt_prev);
        memcpy(s->alpha_out, d1, sizeof(d1));
        if (s->rie_gain > 0.0 && s->has_prev2) { /* Estimator._rate_integration_error */
            double g = s->rie_gain * dt / 12.0;
            for (int i = 0; i < 3; i++) {
                double e = g * (d1[i] - 2.0 * d0[i] + dm[i]);
                s->P[IDX(9 + i, 9 + i)] += e * e;
            }
        }
    }
    s->t = t;
    if (held) {
        s->has_prev2 = 0;
    } else {
        memcpy(s->drive_prev2, s->drive_prev, sizeof(d1));
        s->has_prev2 = 1;
    }
    s->dt_prev = dt;
    memcpy(s->f_prev, f_raw, sizeof(f1));
    memcpy(s->drive_prev, drive_raw, sizeof(d1));
    int st = 0;
    if (s->rec_on) { /* Estimator._recovery_imu + AttitudeRecovery.imu, after the mechanization, before any update */
        const double *w = s->mode == AN_TINS ? d1 : (gyro_raw != NULL ? gyro_raw : &s->nom[AN_W]);
        for (int i = 0; i < 3; i++)
            s->rec_sw[i] += w[i] * dt;
        for (int i = 0; i < 3; i++)
            s->rec_sf[i] += f1[i] * dt;
        s->rec_sdt += dt;
        if (s->rec_sdt >= s->rec_period)
            st |= AN_RECOVERY_DUE;
    }
    /* Estimator._propagate_covariance */
    s->dt_acc += dt;
    s->decim += 1;
    if (s->decim >= s->propagation_decimation) {
        an_dynamics(s, s->nom, f1, s->mode, s->F_);
        an_predict(s, s->dt_acc);
        s->decim = 0;
        s->dt_acc = 0.0;
        st |= AN_PROPAGATED;
        if (an_check(s)) {
            an_sigmas(s);
            return st | AN_REPAIR;
        }
    }
    return st | an_epoch_finish(s, t, gyro_raw);
}
