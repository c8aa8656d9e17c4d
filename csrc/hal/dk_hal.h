/*
 * dk_hal.h - the HAL in C: functions on pins in C memory, and the threads that run
 * them tick by tick (a whole stretch of simulated time in one call).
 */
#ifndef DK_HAL_H
#define DK_HAL_H

#include <stddef.h>
#include <stdint.h>
#include "dk_status.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* As in LinuxCNC, a component's pins are pointers: a pin on a signal points at the
   signal's value, an unlinked pin at its own (src/deltakins/hal/core.py repoints
   them on link and unlink).  A HAL function is (funct, arg): it reads and writes
   through the pointers in *arg.  Bit pins are _Bool, float pins double. */
typedef int (*dk_hal_funct)(void *arg, int64_t now_ns, int64_t period_ns);

/* A function may also say how many of its next ticks are quiet (at most 'most'):
   ticks that, with its input pins as they are now, would write to every pin and
   register the value it holds already and change its own state only in a way 'pass'
   applies for n ticks at once (stepgen's accumulator adding n increments).  When
   every call of a thread has both and all are quiet, dk_hal_run_threads passes that
   many ticks in one step: a base thread between two steps (most of its ticks) costs
   almost nothing, with the results of running them.  NULL: never quiet.  A call
   that is not quiet returns 0, or -k when it knows that none of its next k ticks can
   be (its timers run that long): the thread asks again only after them. */
typedef ptrdiff_t (*dk_hal_quiet)(void *arg, int64_t now_ns, int64_t period_ns,
                                  ptrdiff_t most);
typedef void (*dk_hal_pass)(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t n);

typedef struct dk_hal_call {
    dk_hal_funct funct;
    void *arg;
    dk_hal_quiet quiet;       /* both or neither */
    dk_hal_pass pass_ticks;
} dk_hal_call;

/* n_ticks ticks of a thread: tick t at first_ns + t * period_ns calls every function
   of calls[] in order.  Returns DK_OK, -DK_BAD_ARGUMENT for a malformed call, or the
   first negative status a function returned, with *failed = t * n_calls + c of that
   call (the ticks before it, and the calls before it in its tick, have run). */
int dk_hal_run(const dk_hal_call *calls, ptrdiff_t n_calls, ptrdiff_t n_ticks,
               int64_t first_ns, int64_t period_ns, ptrdiff_t *failed);
/* The same, the first tick starting at calls[first_call] (0 <= first_call < n_calls,
   or 0 without calls): to resume a tick after the failed call's cause was fixed
   (a block loaded, a log emptied) without running the calls before it again.
   dk_hal_run is dk_hal_run_from with first_call 0. */
int dk_hal_run_from(const dk_hal_call *calls, ptrdiff_t n_calls, ptrdiff_t n_ticks,
                    ptrdiff_t first_call, int64_t first_ns, int64_t period_ns,
                    ptrdiff_t *failed);

/* Threads of C functions run together, as the HAL's simulated time runs them: every
   tick due by end_ns in time order, at a shared instant the thread of lower index
   first (the caller orders them fastest first).  A thread's next_ns is its next
   tick's time and ticks its count, both updated.  On the first call that fails, the
   run stops with *failed_thread, *failed_call; that tick stays due (next_ns, ticks
   unchanged, the calls before the failed one have run), and when its cause is fixed
   the run goes on with resume_thread, resume_call = those two (-1: a fresh start).
   Quiet ticks (dk_hal_quiet) of a thread whose calls all have quiet and pass are
   passed at once unless its no_passing is set.
   Returns DK_OK, -DK_BAD_ARGUMENT, or the failed call's status. */
typedef struct dk_hal_thread {
    const dk_hal_call *calls;
    ptrdiff_t n_calls;
    int64_t period_ns;
    int64_t next_ns;
    int64_t ticks;
    int64_t passed;           /* of those ticks, the quiet ones passed at once */
    _Bool no_passing;         /* 1: every tick runs its calls (the reference) */
} dk_hal_thread;

int dk_hal_run_threads(dk_hal_thread *threads, ptrdiff_t n_threads, int64_t end_ns,
                       ptrdiff_t resume_thread, ptrdiff_t resume_call,
                       ptrdiff_t *failed_thread, ptrdiff_t *failed_call);

/* A probe: a HAL function that only notes when it ran, (now_ns, tag) pairs in a log
   that probes may share; it fails (-DK_BAD_ARGUMENT) when the log is full.  What the
   order of ticks and threads is checked with. */
typedef struct dk_hal_probe_log {
    int64_t *entries;         /* 2 * capacity */
    ptrdiff_t len, capacity;
} dk_hal_probe_log;

typedef struct dk_hal_probe {
    dk_hal_probe_log *log;
    int64_t tag;
} dk_hal_probe;

int dk_hal_probe_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* A function that does nothing (DK_OK): one that exists where LinuxCNC has it, with
   no work here (motion-command-handler: deltakins' motion takes its commands from
   the planner, not from task's NML). */
int dk_hal_nothing_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* cdef-end */

#endif /* DK_HAL_H */
