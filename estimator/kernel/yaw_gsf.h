/* The in-motion yaw filters of estimator/yaw_gsf.py (YawGsf: a Gaussian sum of yaw EKFs beside one AHRS) in C, for
 * the compiled kernel's path (issue 18: the numpy bank was the whole GPS-update miss and ~10 us per epoch).
 *
 * yaw_gsf.py is the reference: every step here follows it operation by operation, with the orders of the numpy
 * operations it uses (see yaw_gsf.c): the same bits on the machine the parity test measured. The one step that
 * stays in numpy is the AHRS's renormalization every 64th step (an SVD): an_gsf_predict returns AN_GSF_RENORM
 * there, the Python side renormalizes C0 in place and calls an_gsf_predict_ekf to finish the step.
 *
 * Also a cffi declaration (kernel/build.py strips the lines starting with '#'): plain declarations, no macros.
 * Arrays are sized for at most 16 models (AN_GSF_MAX_MODELS); the first n are used, in numpy's layouts:
 * X (n, 3), P (n, 3, 3), weights (n), psi (n), accel_model (n, 2), C0 (3, 3), all row major.
 */
#ifndef ALPHANAV_YAW_GSF_H
#define ALPHANAV_YAW_GSF_H

#include "kernel.h"

enum { AN_GSF_MAX_MODELS = 16 };

/* Status bits of an_gsf_predict / an_gsf_flush / an_gsf_fuse. */
enum {
    AN_GSF_RENORM = 1,  /* the AHRS is due its renormalization: do it, then call an_gsf_predict_ekf */
    AN_GSF_RESET = 2,   /* the bank collapsed (or S was not positive) and starts again: YawGsf.resets += 1 */
    AN_GSF_FUSE_PENDING = 4 /* an_gsf_gps stopped before the velocity fusion (see there) */
};

typedef struct {
    /* YawGsfConfig (set once) */
    int n;
    double tilt_gain, gyro_bias_gain, bias_learn_below_rps, gyro_bias_limit_rps;
    double accel_noise_mps2, gyro_noise_rps;
    int forward_motion;
    double accel_filter_s, min_vel_std_mps, innovation_clip_sigma;
    /* state: YawGsf's attributes of the same names */
    double C0[9];
    double psi[16];
    double gyro_bias_b[3];
    double X[48];
    double P[144];
    double weights[16];
    double accel_model[32];
    double f_lpf[3];
    int has_f_lpf, tilt_aligned, vel_started;
    long steps;
    int has_prev;
    double t_prev, v_prev[3];
    double accel_track[3];
    int track_valid;
    double yaw, yaw_var;
    /* the step a renormalization interrupted (an_gsf_predict_ekf's inputs) */
    double pend_f[3], pend_dt;
} an_gsf;

/* YawGsf.predict up to the AHRS step; AN_GSF_RENORM: renormalize C0, then an_gsf_predict_ekf finishes the step */
int an_gsf_predict(an_gsf *g, const double *omega_ib_b, const double *f_ib_b, double dt);
/* the rest of YawGsf.predict (the models' EKFs) with the inputs an_gsf_predict kept */
void an_gsf_predict_ekf(an_gsf *g);
/* AttitudeRecovery._flush on the kernel's sums (an_state.rec_sw, rec_sf, rec_sdt): the mean rate and specific
 * force over the summed epochs into an_gsf_predict (when rec_sdt > 0), the sums zeroed */
int an_gsf_flush(an_gsf *g, an_state *s);
/* YawGsf.fuse_velocity */
int an_gsf_fuse(an_gsf *g, double time, const double *v_eb_n, double vel_std, double delay_s);
/* AttitudeRecovery.gps_velocity in one call: an_gsf_flush, then an_gsf_fuse; when the flush needs its
 * renormalization (AN_GSF_RENORM), the fusion is left to the caller (AN_GSF_FUSE_PENDING): renormalize, call
 * an_gsf_predict_ekf, then an_gsf_fuse */
int an_gsf_gps(an_gsf *g, an_state *s, double time, const double *v_eb_n, double vel_std, double delay_s);
/* YawGsf.attitude: q_nb (w, x, y, z) of the AHRS with its yaw replaced by the composite yaw */
void an_gsf_attitude(const an_gsf *g, double *q);

#endif
