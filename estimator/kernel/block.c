/* an_epochs: the per-epoch kernel (kernel.c's an_epoch, unchanged) over a run of epochs given as arrays, so that
 * a replay calls C once per run instead of once per epoch; what Python does between epochs (status records,
 * counters, the state) it does afterwards from the recorded rows. See block.h. */
#include <string.h>

#include "kernel.h"
#include "yaw_gsf.h"
#include "block.h"

/* the 46 doubles of an_state from nom on (kernel.h: nom, b_a, b_alpha, b_g, alpha_out, std are contiguous) */
enum { AN_OUT = 46 };

int an_epochs(an_state *s, an_gsf *gsf, int n, const double *t, const double *f, const double *drive,
              const double *gyro, int stop_mask, double watch_t0, double watch_window_s, int *status, double *out,
              double *ratio, double *z, double *S, int *gsf_status)
{
    for (int k = 0; k < n; k++) {
        int st = an_epoch(s, t[k], f + 3 * k, drive + 3 * k, gyro + 3 * k, 0);
        gsf_status[0] = -1;
        if (gsf != NULL && (st & stop_mask) == AN_RECOVERY_DUE) {
            /* the recovery's flush, which only the bank reads: here, or (a status for Python) stop after it */
            gsf_status[0] = an_gsf_flush(gsf, s);
            if (gsf_status[0] == 0)
                st &= ~AN_RECOVERY_DUE;
        }
        status[k] = st;
        memcpy(out + AN_OUT * k, s->nom, AN_OUT * sizeof(double));
        ratio[k] = s->ratio;
        memcpy(z + 3 * k, s->z, sizeof(s->z));
        memcpy(S + 9 * k, s->S, sizeof(s->S));
        if (st & stop_mask) /* AN_RECOVERY_DUE left in: the flush asked for Python (or gsf is NULL) */
            return k + 1;
        if (s->watch_on && (st & AN_GYRO_ACCEPTED) && !(t[k] - watch_t0 < watch_window_s))
            return k + 1;
    }
    return n;
}
