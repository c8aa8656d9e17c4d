/*
 * dk_motion.c - the motion module's servo-rate function: the trajectory's next sample
 * onto the joints' pins, following errors and non-finite feedback checked, a trace
 * row recorded (dk_motion.h).
 *
 * It replaces a Python function and must give its results to the bit: the formulas
 * and the order of their operations are the Python module's, and current-vel uses
 * math.dist's own algorithm (a plain sqrt of the sum of squares differs from it in
 * the last bit for about one sample in 25).  Nothing here may be fused into an FMA
 * (the build targets baseline x86-64, which has none): the error-free squaring below
 * and the Python results depend on every product being rounded on its own.
 */
#include <math.h>

#include "dk_motion.h"

/* CPython 3.11's vector_norm (Modules/mathmodule.c, what math.dist and math.hypot
   call) for the n values |p[i] - q[i]|, whose largest is max: the values scaled by a
   power of two (exact) so that the largest is in [0.5, 1), each square split
   exactly into hi*hi + 2*hi*lo + lo*lo (Veltkamp-Dekker), the pieces summed with
   Neumaier compensation above an initial 1.0, and one differential correction of
   the square root.  The differences are recomputed rather than stored: no buffer. */
static double vector_norm(ptrdiff_t n, const double *p, const double *q, double max,
                          int found_nan)
{
    const double T27 = 134217729.0;  /* 2^27 + 1, the Veltkamp splitter */
    double x, t, hi, lo, h, scale, oldcsum, csum = 1.0, frac1 = 0.0, frac2 = 0.0,
        frac3 = 0.0;
    int max_e;

    if (isinf(max))
        return max;
    if (found_nan)
        return NAN;
    if (max == 0.0 || n <= 1)
        return max;
    frexp(max, &max_e);
    if (max_e < -1023) {
        /* 2^-max_e would overflow: CPython divides by max instead */
        for (ptrdiff_t i = 0; i < n; i++) {
            x = fabs(p[i] - q[i]) / max;
            x = x * x;
            oldcsum = csum;
            csum += x;
            frac1 += (oldcsum - csum) + x;
        }
        return max * sqrt(csum - 1.0 + frac1);
    }
    scale = ldexp(1.0, -max_e);
    for (ptrdiff_t i = 0; i < n; i++) {
        x = fabs(p[i] - q[i]) * scale;
        t = x * T27;
        hi = t - (t - x);
        lo = x - hi;
        x = hi * hi;
        oldcsum = csum;
        csum += x;
        frac1 += (oldcsum - csum) + x;
        x = 2.0 * hi * lo;
        oldcsum = csum;
        csum += x;
        frac2 += (oldcsum - csum) + x;
        frac3 += lo * lo;  /* below half an ulp of csum: kept apart */
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
    /* the correction: csum - h^2, with h^2 split exactly as the squares were */
    x = h;
    t = x * T27;
    hi = t - (t - x);
    lo = x - hi;
    x = -hi * hi;
    oldcsum = csum;
    csum += x;
    frac1 += (oldcsum - csum) + x;
    x = -2.0 * hi * lo;
    oldcsum = csum;
    csum += x;
    frac2 += (oldcsum - csum) + x;
    x = -lo * lo;
    oldcsum = csum;
    csum += x;
    frac3 += (oldcsum - csum) + x;
    x = csum - 1.0 + (frac1 + frac2 + frac3);
    return (h + x / (2.0 * h)) / scale;
}

/* math.dist(p, q): the largest difference and whether one is NaN first, as CPython
   gathers them. */
static double dist(ptrdiff_t n, const double *p, const double *q)
{
    double max = 0.0;
    int found_nan = 0;
    for (ptrdiff_t i = 0; i < n; i++) {
        double x = fabs(p[i] - q[i]);
        found_nan |= isnan(x);
        if (x > max)
            max = x;
    }
    return vector_norm(n, p, q, max, found_nan);
}

int dk_motion_dist(ptrdiff_t n, const double *p, const double *q, double *out)
{
    if (n < 0 || out == NULL || (n > 0 && (p == NULL || q == NULL)))
        return -DK_BAD_ARGUMENT;
    *out = dist(n, p, q);
    return DK_OK;
}

/* The joint's following-error limit: LinuxCNC's rule, growing with the commanded
   speed from MIN_FERROR at rest to FERROR at MAX_VELOCITY.  As Python's
   max(least, x): x only when it is greater (a NaN x gives least). */
static double ferror_limit(const dk_motion_joint *j)
{
    double x = j->max_velocity > 0 ? j->ferror * fabs(j->vel_cmd) / j->max_velocity
                                   : j->ferror;
    return x > j->min_ferror ? x : j->min_ferror;
}

/* Pointers to pins: n of them, each set. */
static int pins_set(ptrdiff_t n, void *const *pins)
{
    if (n < 0 || (n > 0 && pins == NULL))
        return 0;
    for (ptrdiff_t k = 0; k < n; k++) {
        if (pins[k] == NULL)
            return 0;
    }
    return 1;
}

static int valid_wait(const dk_motion *m)
{
    const dk_motion_wait *w = &m->wait;
    if (!w->active)
        return 1;
    if (w->mode < DK_MOTION_WAIT_IMMEDIATE || w->mode > DK_MOTION_WAIT_LOW
        || (w->analog && w->mode != DK_MOTION_WAIT_IMMEDIATE) || w->index < 0
        || w->index >= (w->analog ? m->n_ain : m->n_din) || w->held_ns < 0
        || (w->timeout_ns < 0 && w->timeout_ns != DK_MOTION_NO_TIMEOUT))
        return 0;
    return 1;
}

static int valid(const dk_motion *m)
{
    if (m->n_joints < 0 || (m->n_joints > 0 && m->joints == NULL))
        return 0;
    for (ptrdiff_t n = 0; n < m->n_joints; n++) {
        const dk_motion_joint *j = &m->joints[n];
        if (j->amp_enable_out == NULL || j->pos_cmd == NULL || j->motor_pos_cmd == NULL
            || j->motor_pos_fb == NULL || j->f_error == NULL || j->f_error_lim == NULL
            || j->f_errored == NULL)
            return 0;
    }
    if (m->n_axes < DK_MOTION_MIN_AXES || m->n_axes > DK_MOTION_AXES)
        return 0;
    for (ptrdiff_t a = 0; a < m->n_axes; a++) {
        if (m->axis[a] == NULL)
            return 0;
    }
    if (m->program_line == NULL || m->current_vel == NULL || m->in_position == NULL
        || m->enable == NULL)
        return 0;
    if (!pins_set(m->n_din, (void *const *)m->din) || !pins_set(m->n_ain, (void *const *)m->ain)
        || !pins_set(m->n_misc, (void *const *)m->misc)
        || (m->estop != NULL && *m->estop == NULL))
        return 0;
    if (m->n_samples < 0 || m->next_sample < 0 || m->next_sample > m->n_samples)
        return 0;
    if (m->n_samples > 0 && (m->t == NULL || m->points == NULL || m->joint_samples == NULL
                             || m->lines == NULL))
        return 0;
    if (m->trace_len < 0 || m->trace_capacity < 0 || m->trace_len > m->trace_capacity)
        return 0;
    /* a trace without room could never take its row: every tick would ask for a drain */
    if (m->record && (m->trace_capacity == 0 || m->trace_t == NULL || m->trace_cmd == NULL
                      || m->trace_fb == NULL || m->trace_point == NULL
                      || m->trace_line == NULL))
        return 0;
    if (m->held_ns < 0 || m->time_limit_ns < 0 || !valid_wait(m))
        return 0;
    return 1;
}

/* The row of a tick that commanded a sample (or held for a wait), read from the pins
   as they are now (a motor-pos-fb looped back to motor-pos-cmd reads the new
   command). */
static void record(dk_motion *m)
{
    ptrdiff_t r = m->trace_len++;
    m->trace_t[r] = m->time;
    const ptrdiff_t w = m->n_axes;
    for (ptrdiff_t n = 0; n < w; n++) {
        const dk_motion_joint *j = n < m->n_joints ? &m->joints[n] : NULL;
        m->trace_cmd[w * r + n] = j != NULL ? *j->pos_cmd : NAN;
        m->trace_fb[w * r + n] = j != NULL ? *j->motor_pos_fb : NAN;
    }
    for (ptrdiff_t a = 0; a < w; a++)
        m->trace_point[w * r + a] = *m->axis[a];
    m->trace_line[r] = *m->program_line;
}

/* The column of a sample's first value that is not finite (the time, then the
   point's w values, then joints 0-2: DK_MOTION_SAMPLE_TIME, 0 to w + 2), or -2 when
   every value is. */
static ptrdiff_t bad_column(double t, const double *point, ptrdiff_t w, const double *joints)
{
    if (!isfinite(t))
        return DK_MOTION_SAMPLE_TIME;
    for (ptrdiff_t a = 0; a < w; a++) {
        if (!isfinite(point[a]))
            return a;
    }
    for (int n = 0; n < 3; n++) {
        if (!isfinite(joints[n]))
            return w + n;
    }
    return -2;
}

static double column_value(ptrdiff_t column, double t, const double *point, ptrdiff_t w,
                           const double *joints)
{
    if (column == DK_MOTION_SAMPLE_TIME)
        return t;
    return column < w ? point[column] : joints[column - w];
}

/* Why the machine may not move this tick (an abort's reason), or DK_MOTION_RUNNING:
   motion.enable, then the E-stop input, then the misc-error inputs (the first set). */
static int32_t stop_reason(const dk_motion *m, ptrdiff_t *which)
{
    if (!*m->enable)
        return DK_MOTION_ENABLE_LOST;
    if (m->estop != NULL && !**m->estop)
        return DK_MOTION_ESTOP;
    for (ptrdiff_t k = 0; k < m->n_misc; k++) {
        if (*m->misc[k]) {
            *which = k;
            return DK_MOTION_MISC_ERROR;
        }
    }
    return DK_MOTION_RUNNING;
}

static void abort_now(dk_motion *m, int32_t why)
{
    m->abort = why;
    m->abort_time = m->time;
    m->done = 1;
}

static void end_wait(dk_motion *m, double result, _Bool timed_out)
{
    dk_motion_wait *w = &m->wait;
    w->active = 0;
    w->result = result;
    w->timed_out = timed_out;
    m->waits++;
    m->last_wait_ns = w->held_ns;
}

/* The wait's check of this tick, before anything else of it: the input's condition,
   then the timeout (what it has held so far).  A rise or a fall needs the other level
   seen first, in an earlier tick (LinuxCNC's task arms it the same way).  Running the
   same tick again finds the same: held_ns changes only when the tick holds. */
static void check_wait(dk_motion *m)
{
    dk_motion_wait *w = &m->wait;
    double value;
    _Bool high = 0;
    if (w->analog) {
        value = *m->ain[w->index];
        if (!isfinite(value)) {
            /* no value for #5399: a fault, not a number the program would go on with */
            w->active = 0;
            m->abort_joint = w->index;
            m->abort_value = value;
            abort_now(m, DK_MOTION_BAD_INPUT);
            return;
        }
    } else {
        high = *m->din[w->index];
        value = high ? 1.0 : 0.0;
    }
    _Bool met;
    switch (w->mode) {
    case DK_MOTION_WAIT_RISE:
        met = w->armed && high;
        w->armed |= !high;
        break;
    case DK_MOTION_WAIT_FALL:
        met = w->armed && !high;
        w->armed |= high;
        break;
    case DK_MOTION_WAIT_HIGH:
        met = high;
        break;
    case DK_MOTION_WAIT_LOW:
        met = !high;
        break;
    default:
        met = 1;
        break;
    }
    if (met)
        end_wait(m, value, 0);
    else if (w->timeout_ns != DK_MOTION_NO_TIMEOUT && w->held_ns >= w->timeout_ns)
        end_wait(m, -1.0, 1);
}

/* A tick of a wait: the joints hold where they are (at rest: their commanded velocity
   0), a row at this tick's time, and every later planned time a period later.  At the
   time limit the program aborts instead. */
static void hold(dk_motion *m, int64_t now_ns, int64_t period_ns)
{
    if (now_ns > m->time_limit_ns - period_ns) {
        m->wait.active = 0;
        abort_now(m, DK_MOTION_WAIT_LIMIT);
        *m->current_vel = 0.0;
        return;
    }
    m->wait.held_ns += period_ns;
    m->held_ns += period_ns;
    m->shift = (double)m->held_ns * 1e-9;
    for (ptrdiff_t n = 0; n < m->n_joints; n++)
        m->joints[n].vel_cmd = 0.0;
    *m->current_vel = 0.0;
    *m->in_position = 1;
    m->time += (double)period_ns * 1e-9;
    if (m->record)
        record(m);
}

/* The next sample's planned time, when there is one. */
static _Bool next_time(const dk_motion *m, double *t)
{
    if (m->next_sample >= m->n_samples)
        return 0;
    *t = m->t[m->next_sample];
    return 1;
}

/* What this tick needs from the caller first, or DK_OK: an event due, the next block,
   room in the trace.  Sets event_time with an event. */
static int needs(dk_motion *m, int64_t period_ns)
{
    double t = 0.0;
    _Bool sample = next_time(m, &t);
    if (m->wait.active)
        return m->record && m->trace_len >= m->trace_capacity ? -DK_MOTION_TRACE_FULL : DK_OK;
    if (m->has_event && (!sample || !(t < m->next_event))) {
        m->event_time = sample ? t + m->shift : m->time + (double)period_ns * 1e-9;
        return -DK_MOTION_EVENT;
    }
    if (!sample)
        return m->ended ? DK_OK : -DK_MOTION_STARVED;
    if (m->record && m->trace_len >= m->trace_capacity)
        return -DK_MOTION_TRACE_FULL;
    return DK_OK;
}

int dk_motion_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_motion *m = arg;
    if (m == NULL || !valid(m) || period_ns <= 0)
        return -DK_BAD_ARGUMENT;
    ptrdiff_t which = 0;
    const int32_t why_stop = stop_reason(m, &which);
    const _Bool enabled = why_stop == DK_MOTION_RUNNING;
    const _Bool checked = m->check_ferror && !m->done;

    /* First, without writing anything (but a wait's end), whether this tick commands a
       sample or holds for a wait: if it does and the caller must act first (an event
       due, the block used up, the trace full), the tick is run again from the start.
       (These are the reads the check below makes; they could differ from it only if a
       joint's motor-pos-fb were netted to another joint's f-error or f-error-lim,
       which that check writes first; the checks after it cover that case.) */
    _Bool stops = 0;
    for (ptrdiff_t n = 0; !m->done && n < m->n_joints; n++) {
        const dk_motion_joint *j = &m->joints[n];
        stops |= !isfinite(*j->motor_pos_fb);
        if (checked)
            stops |= fabs(*j->motor_pos_cmd - *j->motor_pos_fb) > ferror_limit(j);
    }
    if (!m->done && !stops && enabled) {
        if (m->wait.active)
            check_wait(m);
        if (!m->done) {
            int rc = needs(m, period_ns);
            if (rc != DK_OK)
                return rc;
        }
    }
    const _Bool running = !m->done;

    /* following errors: of the command of the last tick, against the feedback now */
    ptrdiff_t lost = -1;  /* the first joint whose feedback is not finite */
    double lost_value = 0.0;
    for (ptrdiff_t n = 0; n < m->n_joints; n++) {
        dk_motion_joint *j = &m->joints[n];
        *j->amp_enable_out = enabled;
        double fb = *j->motor_pos_fb;
        double fe = *j->motor_pos_cmd - fb;
        *j->f_error = fe;
        if (fabs(fe) > j->max_ferror)
            j->max_ferror = fabs(fe);
        if (running && lost < 0 && !isfinite(fb)) {
            lost = n;
            lost_value = fb;
        }
        if (checked && running) {
            double limit = ferror_limit(j);
            *j->f_error_lim = limit;
            if (fabs(fe) > limit) {
                *j->f_errored = 1;
                m->abort = DK_MOTION_FERROR;
                m->abort_joint = n;
                m->abort_ferror = fe;
                m->abort_limit = limit;
                m->abort_time = m->time;
                m->done = 1;
            }
        }
    }
    if (lost >= 0) {
        /* no drive can be followed on a feedback that is not a number: a fault, which
           no following-error limit would catch (NaN compares false) */
        m->abort_joint = lost;
        m->abort_value = lost_value;
        abort_now(m, DK_MOTION_NONFINITE_FB);
    }
    if (m->done)
        return DK_OK;
    if (!enabled) {
        /* as LinuxCNC's motion when the machine goes off or e-stop opens: the program
           is aborted, the joints hold where they are */
        if (why_stop == DK_MOTION_MISC_ERROR)
            m->abort_joint = which;
        m->wait.active = 0;
        abort_now(m, why_stop);
        *m->current_vel = 0.0;
        return DK_OK;
    }
    int rc = needs(m, period_ns);  /* only with the netting above */
    if (rc != DK_OK)
        return rc;
    if (m->wait.active) {
        hold(m, now_ns, period_ns);
        return DK_OK;
    }
    if (m->next_sample >= m->n_samples) {
        m->done = 1;
        *m->in_position = 1;
        *m->current_vel = 0.0;
        return DK_OK;
    }

    ptrdiff_t k = m->next_sample;
    const double t = m->t[k] + m->shift;
    const ptrdiff_t w = m->n_axes;
    const double *point = m->points + w * k;
    const double *joints = m->joint_samples + 3 * k;
    ptrdiff_t bad = bad_column(t, point, w, joints);
    if (bad != -2) {
        /* a planner's bug or a corrupted block: nothing of it is commanded */
        m->abort_joint = bad;
        m->abort_value = column_value(bad, t, point, w, joints);
        m->abort_sample_time = t;
        m->abort_line = m->lines[k];
        abort_now(m, DK_MOTION_BAD_SAMPLE);
        return DK_OK;
    }
    m->next_sample++;
    const double dt = t - m->time;
    const _Bool moving = dt > 0 && m->has_last;
    for (ptrdiff_t n = 0; n < m->n_joints; n++) {
        dk_motion_joint *j = &m->joints[n];
        /* joint n = axis n beyond the arms (rotarydeltakins' pass-through); a joint
           past the machine's axes has none: it stays at 0 */
        double value = n < 3 ? joints[n] : n < w ? point[n] : 0.0;
        if (moving)
            j->vel_cmd = (value - *j->motor_pos_cmd) / dt;
        *j->pos_cmd = value;
        *j->motor_pos_cmd = value;
    }
    for (ptrdiff_t a = 0; a < w; a++)
        *m->axis[a] = point[a];
    if (moving)
        *m->current_vel = dist(3, point, m->last) / dt;
    *m->program_line = m->lines[k];
    *m->in_position = 0;
    for (ptrdiff_t a = 0; a < w; a++)
        m->last[a] = point[a];
    m->has_last = 1;
    m->time = t;
    if (m->record)
        record(m);
    return DK_OK;
}
