/*
 * dk_hal.c - a HAL thread's loop in C.
 *
 * A thread whose functions are all C (stepgen.make-pulses, parport.N.read/write/reset
 * in a base thread) runs many ticks in one call from Python: the calls are the same
 * as one tick at a time, so the results are too, at a fraction of the cost.
 */
#include "deltakins.h"

int dk_hal_run_from(const dk_hal_call *calls, ptrdiff_t n_calls, ptrdiff_t n_ticks,
                    ptrdiff_t first_call, int64_t first_ns, int64_t period_ns,
                    ptrdiff_t *failed)
{
    if ((calls == NULL && n_calls > 0) || n_calls < 0 || n_ticks < 0 || period_ns <= 0
        || failed == NULL)
        return -DK_BAD_ARGUMENT;
    /* a call of the thread, or 0 for a thread without calls */
    if (first_call < 0 || (n_calls > 0 ? first_call >= n_calls : first_call != 0))
        return -DK_BAD_ARGUMENT;
    for (ptrdiff_t c = 0; c < n_calls; c++) {
        if (calls[c].funct == NULL)
            return -DK_BAD_ARGUMENT;
    }
    *failed = -1;
    /* the first tick resumes where a failed call was fixed: the calls before it in
       that tick have run already */
    ptrdiff_t from = first_call;
    for (ptrdiff_t t = 0; t < n_ticks; t++) {
        int64_t now = first_ns + (int64_t)t * period_ns;
        for (ptrdiff_t c = from; c < n_calls; c++) {
            int rc = calls[c].funct(calls[c].arg, now, period_ns);
            if (rc < 0) {
                *failed = t * n_calls + c;
                return rc;
            }
        }
        from = 0;
    }
    return DK_OK;
}

int dk_hal_run(const dk_hal_call *calls, ptrdiff_t n_calls, ptrdiff_t n_ticks,
               int64_t first_ns, int64_t period_ns, ptrdiff_t *failed)
{
    return dk_hal_run_from(calls, n_calls, n_ticks, 0, first_ns, period_ns, failed);
}
