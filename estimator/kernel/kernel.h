/* alphanav's compiled per-epoch estimator kernel: the hot path of estimator/navigator.py in C.
 *
 * The numpy/Python implementation (estimator/mechanization.py, error_model.py, kalman.py, navigator.py) is the
 * reference; every function here follows it operation by operation (same order, no fused multiply-add:
 * compiled with -ffp-contract=off), so the scalar parts (mechanization, dynamics matrix, correction) give the
 * same bits as the reference and the matrix products differ from numpy's BLAS only in summation order.
 *
 * This header is also the cffi declaration (kernel/build.py strips the lines starting with '#'): plain
 * declarations only, no macros.
 */
#ifndef ALPHANAV_KERNEL_H
#define ALPHANAV_KERNEL_H

/* Mode numbers (the Python side maps estimator.state.Mode onto them). */
enum { AN_TINS = 0, AN_AINS = 1, AN_AAINS = 2 };

/* Layout of an_state.nom: the Nominal of mechanization.py as 16 doubles. */
enum {
    AN_LAT = 0, AN_LON = 1, AN_H = 2, AN_LAT_C = 3, AN_LON_C = 4, AN_H_C = 5,
    AN_V = 6, AN_Q = 9, AN_W = 13, AN_NOM = 16
};

/* Status bits returned by an_epoch / an_epoch_finish / an_gyro. */
enum {
    AN_PROPAGATED = 1,      /* the covariance was propagated this epoch */
    AN_REPAIR = 2,          /* the propagated covariance failed its check: repair it, then call an_epoch_finish */
    AN_NOT_FINITE = 4,      /* the solution is non-finite or implausible: a numerical fault (nothing fused) */
    AN_GYRO_FUSED = 8,      /* a gyro update was tested (accepted or rejected) */
    AN_GYRO_ACCEPTED = 16,  /* ... and accepted */
    AN_GYRO_S = 32,         /* ... with a positive-definite S (an_state.S, .z, .nis valid) */
    AN_RELEARN = 64,        /* the angular-accelerometer bias was set to be relearned */
    AN_GYRO_RESET = 128,    /* persistent gyro rejection: the rate was reset to the gyro */
    AN_RECOVERY_DUE = 256   /* the recovery's input sums span its filter period: hand them to the yaw filters */
};

typedef struct {
    /* constants of estimator/earth.py, set by the Python side from the module's own values */
    double A, E2, OMEGA_IE, GAMMA_E, K_SOMIGLIANA, F, M, TWO_OVER_A, THREE_OVER_A2;
    /* configuration (set once) */
    int mode;
    int propagation_decimation, gyro_update_decimation;
    double q_c[18];           /* diagonal of the continuous process noise */
    double max_var[18];       /* variance bounds */
    double thr_gyro;          /* chi-square gate of the gyro update */
    double r_gyro;            /* variance of one gyro sample, (rad/s)^2 */
    double watch_gain, gyro_bias_watch_s, gyro_bias_alarm, relearn_var, gyro_reset_after_s;
    double max_speed2, max_abs_height;
    /* noise.rate_integration_error_gain (AINS, AAINS: the rate state's trapezoid error into its variance, per
     * epoch) and noise.gyro_scale_factor_std squared (AAINS: (k |omega_gyro|)^2 into each gyro update's variance);
     * 0: off, the paper's model */
    double rie_gain, k_sf2;
    /* navigation state */
    double nom[16];
    /* nom, b_a, b_alpha, b_g, alpha_out, std: contiguous, the 46 doubles a NavState is made of */
    double b_a[3], b_alpha[3], b_g[3];
    double alpha_out[3];
    double std[18];
    double f_prev[3], drive_prev[3], drive_prev2[3];
    int has_prev2;
    double dt_prev, t;
    /* schedules and monitors */
    int decim;
    double dt_acc;
    double gyro_sum[3];
    int gyro_n;
    double gyro_w2; /* sum of |omega_gyro|^2 of the gyro samples in gyro_sum (k_sf2 > 0 only), (rad/s)^2 */
    double innov_mean[3];
    double watch_rest_until, t_gyro, t_gyro_accepted;
    /* results of the latest gyro update; relearns counts the bias relearns of the latest an_gyro call */
    double z[3], S[9], nis, ratio, dx[18];
    int relearns;
    /* the error covariance, row major, and work space */
    double P[324];
    double F_[324], Phi[324], T1[324];
    /* issue 14 hooks kept in the kernel (issue 18: they ran in Python every epoch). recovery.AttitudeRecovery.imu:
     * the epoch's rate and specific force times dt, summed until rec_sdt >= rec_period (AN_RECOVERY_DUE); the
     * Python side takes the sums then (and before a GPS velocity) and zeroes them. Estimator's unmodelled-gyro-bias
     * watch: every accepted gyro update's attitude correction in body axes, added to eps_sum_b (the watch's one
     * sum: the Python side adds the GPS updates' corrections to the same memory, and ends its windows). */
    int rec_on, watch_on;
    double rec_period, rec_sw[3], rec_sf[3], rec_sdt;
    double eps_sum_b[3];
} an_state;

/* the parts, one by one (the oracle test checks each against its numpy reference) */
void an_step_tins(const an_state *s, double *nom, const double *f0, const double *f1, const double *w0,
                  const double *w1, double dt);
void an_step_ains(const an_state *s, double *nom, const double *f0, const double *f1, const double *a0,
                  const double *a1, double dt, const double *am, double dt_m);
void an_dynamics(const an_state *s, const double *nom, const double *f, int mode, double *F);
void an_predict(an_state *s, double dt);
int an_check(an_state *s);
int an_update_rate(an_state *s, const double *z, double r, double threshold, double *dx);
int an_update3(an_state *s, const double *H, const double *z, const double *R, double threshold, double *dx);
void an_correct(an_state *s, const double *dx);
void an_correct_watched(an_state *s, const double *dx);
void an_sigmas(an_state *s);
int an_solution_ok(const an_state *s);

/* the GPS measurement models of measurements.py (z, H row major 3x18, R 3x3) and Estimator._acceleration_n;
 * fix = (lat, lon, height, pos_std_ne, pos_std_d) */
void an_accel_n(const an_state *s, double *out);
void an_gps_position(const an_state *s, const double *fix, const double *lever_b, double delay, const double *accel_n,
                     double *z, double *H, double *R);
void an_gps_velocity(const an_state *s, const double *lever_b, const double *v_fix, double vel_std, double delay,
                     const double *accel_n, double *z, double *H, double *R);
/* a GPS position (velocity) update in one call: the model above, an_update3 and, accepted, an_correct_watched */
int an_fuse_gps_position(an_state *s, const double *fix, const double *lever_b, double delay, const double *accel_n,
                         double threshold, double *z, double *H, double *R);
int an_fuse_gps_velocity(an_state *s, const double *lever_b, const double *v_fix, double vel_std, double delay,
                         const double *accel_n, double threshold, double *z, double *H, double *R);

/* the whole epoch: mechanization from the previous inputs to (f_raw, drive_raw) at time t, the covariance
 * schedule, the solution check, the gyro update of gyro_raw (NULL: none) and the sigmas */
int an_epoch(an_state *s, double t, const double *f_raw, const double *drive_raw, const double *gyro_raw,
             int held);
/* the rest of an epoch after a covariance repair (AN_REPAIR): solution check, gyro update, sigmas */
int an_epoch_finish(an_state *s, double t, const double *gyro_raw);
/* a gyro sample of epoch t as a measurement (eq. 13), with the decimation, gate, monitors and resets */
int an_gyro(an_state *s, const double *omega_raw, double t);

#endif
