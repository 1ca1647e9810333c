/* A run of epochs through the kernel in one call (issue 18's batch replay): an_epoch over arrays.
 *
 * Declarations only (cffi reads this header too, without its '#' lines). kernel.h comes first.
 */
#ifndef ALPHANAV_BLOCK_H
#define ALPHANAV_BLOCK_H

/* Runs an_epoch (held = 0) on epoch k = 0, 1, ... of t[n], f[3n], drive[3n], gyro[3n] and records after each:
 * status[k], out[46k..] (an_state's 46 doubles from nom on: nominal, biases, alpha_out, std), ratio[k], z[3k..],
 * S[9k..] (the gyro update's, when status[k] says it fused). Stops after the first epoch whose status has a bit of
 * stop_mask, or which accepted a gyro update while the unmodelled-gyro-bias watch's window is due
 * (s->watch_on and !(t[k] - watch_t0 < watch_window_s): the caller's watch runs on that epoch's sums).
 * An epoch whose only stop bit is AN_RECOVERY_DUE, with gsf not NULL, does not stop: its sums go into the
 * recovery's bank here (an_gsf_flush, as KernelAttitudeRecovery.flush does after the epoch), unless that flush
 * returns a status for the Python side (then the loop stops with AN_RECOVERY_DUE still set). gsf_status[0]: that
 * flush's status at the last epoch run, or -1 when it made none. Kernel.h and yaw_gsf.h come first.
 * Returns the number of epochs run (the last one is the stopping one, if any). */
int an_epochs(an_state *s, an_gsf *gsf, int n, const double *t, const double *f, const double *drive,
              const double *gyro, int stop_mask, double watch_t0, double watch_window_s, int *status, double *out,
              double *ratio, double *z, double *S, int *gsf_status);

#endif
