/*
 * dk_hal.c - a HAL thread's loop in C.
 *
 * A thread whose functions are all C (stepgen.make-pulses, parport.N.read/write/reset
 * in a base thread) runs many ticks in one call from Python: the calls are the same
 * as one tick at a time, so the results are too, at a fraction of the cost.
 */
#include <math.h>
#include <stdint.h>

#include "dk_hal.h"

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

/* Whether every call of the thread can say when it is quiet. */
static int can_pass(const dk_hal_thread *t)
{
    if (t->no_passing || t->n_calls == 0)
        return 0;
    for (ptrdiff_t c = 0; c < t->n_calls; c++) {
        if (t->calls[c].quiet == NULL || t->calls[c].pass_ticks == NULL)
            return 0;
    }
    return 1;
}

/* How many of the ticks from now (at most 'most') every call says are quiet; they are
   passed (each call's pass, in the thread's order) and their number returned.  When
   none is, *busy gets how many ticks will not be quiet (as the first call that is not
   said); when fewer than 'most' are, 2: the loop runs the tick after them (which a
   call did not say is quiet) before it asks again.  (Running a tick is always right:
   asking less often changes nothing but the time.) */
static ptrdiff_t pass_quiet(const dk_hal_call *calls, ptrdiff_t n_calls, int64_t now,
                            int64_t period, ptrdiff_t most, ptrdiff_t *busy)
{
    ptrdiff_t n = most;
    for (ptrdiff_t c = 0; c < n_calls; c++) {
        ptrdiff_t q = calls[c].quiet(calls[c].arg, now, period, n);
        if (q <= 0) {
            *busy = q < 0 ? -q : 1;
            return 0;
        }
        if (q < n)
            n = q;
    }
    for (ptrdiff_t c = 0; c < n_calls; c++)
        calls[c].pass_ticks(calls[c].arg, now, period, n);
    /* a call ended the quiet short of 'most': the tick after them is one it does not
       say is quiet (a step, say), run without asking again */
    *busy = n < most ? 2 : 0;
    return n;
}

/* The thread whose tick comes next: the earliest, the faster (lower index) first at a
   shared instant; -1 when none is due by end_ns. */
static ptrdiff_t next_thread(const dk_hal_thread *threads, ptrdiff_t n, int64_t end_ns)
{
    ptrdiff_t best = -1;
    for (ptrdiff_t r = 0; r < n; r++) {
        if (threads[r].next_ns <= end_ns && (best < 0 || threads[r].next_ns < threads[best].next_ns))
            best = r;
    }
    return best;
}

/* The last time (<= end_ns) at which thread r's ticks still come before every other
   thread's next tick: strictly before a thread of lower index, at the same instant
   as one of higher index at the latest.  The other threads do not move while r runs,
   so r's ticks up to it are the ones next_thread would pick one by one. */
static int64_t run_limit(const dk_hal_thread *threads, ptrdiff_t n, ptrdiff_t r, int64_t end_ns)
{
    int64_t limit = end_ns;
    for (ptrdiff_t q = 0; q < n; q++) {
        if (q == r)
            continue;
        int64_t before = q > r ? threads[q].next_ns : threads[q].next_ns - 1;
        if (before < limit)
            limit = before;
    }
    return limit;
}

int dk_hal_run_threads(dk_hal_thread *threads, ptrdiff_t n_threads, int64_t end_ns,
                       ptrdiff_t resume_thread, ptrdiff_t resume_call,
                       ptrdiff_t *failed_thread, ptrdiff_t *failed_call)
{
    if (threads == NULL || n_threads <= 0 || failed_thread == NULL || failed_call == NULL)
        return -DK_BAD_ARGUMENT;
    for (ptrdiff_t r = 0; r < n_threads; r++) {
        const dk_hal_thread *t = &threads[r];
        if (t->period_ns <= 0 || t->n_calls < 0 || (t->calls == NULL && t->n_calls > 0))
            return -DK_BAD_ARGUMENT;
        for (ptrdiff_t c = 0; c < t->n_calls; c++) {
            if (t->calls[c].funct == NULL)
                return -DK_BAD_ARGUMENT;
        }
    }
    if (resume_thread >= n_threads || (resume_thread >= 0 && (resume_call < 0
        || resume_call >= threads[resume_thread].n_calls)))
        return -DK_BAD_ARGUMENT;
    *failed_thread = *failed_call = -1;
    for (;;) {
        ptrdiff_t r = next_thread(threads, n_threads, end_ns);
        if (r < 0)
            return DK_OK;
        dk_hal_thread *t = &threads[r];
        ptrdiff_t from = 0;
        if (resume_thread >= 0) {
            /* the tick a fixed failure stopped: it must be the one due now */
            if (r != resume_thread)
                return -DK_BAD_ARGUMENT;
            from = resume_call;
            resume_thread = -1;
        }
        /* every tick of r before another thread's is due, in one loop: the base
           thread's ticks between two servo ticks without choosing the thread again */
        int64_t limit = run_limit(threads, n_threads, r, end_ns);
        const dk_hal_call *calls = t->calls;
        ptrdiff_t n_calls = t->n_calls;
        int64_t period = t->period_ns, now = t->next_ns;
        int passing = can_pass(t);
        ptrdiff_t busy = 0;  /* ticks to run before asking whether they are quiet */
        do {
            if (passing && from == 0 && --busy <= 0) {
                /* (a quiet tick cannot fail: its calls would change nothing) */
                ptrdiff_t n = pass_quiet(calls, n_calls, now, period,
                                         (ptrdiff_t)((limit - now) / period + 1), &busy);
                if (n > 0) {
                    t->ticks += n;
                    t->passed += n;
                    now += (int64_t)n * period;
                    continue;
                }
            }
            for (ptrdiff_t c = from; c < n_calls; c++) {
                int rc = calls[c].funct(calls[c].arg, now, period);
                if (rc < 0) {
                    /* the tick stays due: next_ns and ticks are those of the failed tick */
                    t->next_ns = now;
                    *failed_thread = r;
                    *failed_call = c;
                    return rc;
                }
            }
            from = 0;
            t->ticks++;
            now += period;
        } while (now <= limit);
        t->next_ns = now;
    }
}

int dk_hal_probe_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_hal_probe *probe = arg;
    (void)period_ns;
    if (probe == NULL || probe->log == NULL || probe->log->entries == NULL
        || probe->log->len < 0 || probe->log->len >= probe->log->capacity)
        return -DK_BAD_ARGUMENT;
    int64_t *e = probe->log->entries + 2 * probe->log->len++;
    e[0] = now_ns;
    e[1] = probe->tag;
    return DK_OK;
}

int dk_hal_nothing_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    (void)arg;
    (void)now_ns;
    (void)period_ns;
    return DK_OK;
}
