/*
 * dk_stepgen.c - software step generation: LinuxCNC's stepgen in position mode, step
 * types 0 (step/dir), 1 (up/down) and 2 (quadrature), with its arithmetic (so counts
 * match LinuxCNC's exactly).
 *
 * Two rates, as in LinuxCNC: dk_stepgen_update_freq runs once per servo period and
 * turns the position command into a target accumulator increment; make_pulses runs
 * every base period, ramps the increment, advances the accumulator and shapes the
 * output pins with three timers (pulse end, dir hold, reversal).  Timers count base
 * periods: the timing parameters are rounded up to whole base periods first, as
 * LinuxCNC's ns timers effectively are.
 *
 * The step types differ only in the parameters they have and in what the two output
 * pins show: type 0 the step pulse and the direction; type 1 the step pulse on 'up'
 * or on 'down' by the direction; type 2 the quadrature state, which a step moves one
 * place along the Gray code.  Types 1 and 2 have no dirsetup (held at 0, so the
 * reversal wait is steplen + dirhold, LinuxCNC's 'dirdelay'), type 2 no stepspace.
 *
 * The results depend on each double operation being rounded as LinuxCNC's are, so
 * nothing here may be fused into an FMA (the build targets baseline x86-64, which has
 * none).
 */
#include <math.h>

#include "dk_stepgen.h"

#define HALF_COUNT ((int64_t)1 << (DK_STEPGEN_PICKOFF - 1))
#define ONE_COUNT ((int64_t)1 << DK_STEPGEN_PICKOFF)
#define INITIAL_BASE_NS 50000   /* LinuxCNC's guess until make_pulses has run */
#define UNSEEN 0xFFFFFFFFu      /* an 'old' value that forces the timing to be re-rounded */

/* floor(accum / 2^PICKOFF) without relying on >> of a negative number. */
static int64_t whole_counts(int64_t accum)
{
    if (accum >= 0)
        return accum >> DK_STEPGEN_PICKOFF;
    return ~(~accum >> DK_STEPGEN_PICKOFF);
}

/* The low 32 bits as a signed value: HAL's s32 counts wrap, like LinuxCNC's. */
static int32_t wrap_s32(int64_t v)
{
    uint32_t u = (uint32_t)v;
    if (u <= 0x7FFFFFFFu)
        return (int32_t)u;
    return (int32_t)(u - 0x80000000u) - 0x7FFFFFFF - 1;
}

int dk_stepgen_init_type(dk_stepgen *sg, dk_stepgen_params *params, int step_type)
{
    if (sg == NULL || step_type < 0 || step_type > 2)
        return -DK_BAD_ARGUMENT;
    *sg = (dk_stepgen){0};
    sg->step_type = step_type;
    /* the half-count offset puts the steps half-way between integer counts */
    sg->accum = HALF_COUNT;
    sg->base_period_ns = INITIAL_BASE_NS;
    sg->rounded_for_ns = INITIAL_BASE_NS;
    sg->old_steplen = sg->old_stepspace = sg->old_dirsetup = sg->old_dirhold = UNSEEN;
    sg->step_len = sg->step_space = sg->dir_setup = sg->dir_hold = 1;
    if (params != NULL) {
        /* LinuxCNC's defaults: 1 ns for each parameter the type has, 0 for the others */
        *params = (dk_stepgen_params){1.0, 0.0, 0.0, 1, step_type < 2, step_type == 0, 1};
    }
    return DK_OK;
}

int dk_stepgen_init(dk_stepgen *sg, dk_stepgen_params *params)
{
    return dk_stepgen_init_type(sg, params, 0);
}

/* The smallest multiple of period_ns >= ns, truncated to u32 as LinuxCNC's HAL
   parameter is. */
static uint32_t round_up(uint32_t ns, int64_t period_ns)
{
    if (ns == 0)
        return 0;
    return (uint32_t)(((int64_t)(ns - 1) / period_ns + 1) * period_ns);
}

/* Round a timing parameter that changed since last time; *periods gets its length in
   base periods. */
static void take_timing(uint32_t *param, uint32_t *old, int32_t *periods, int64_t period_ns)
{
    if (*param == *old)
        return;
    *old = *param = round_up(*param, period_ns);
    *periods = (int32_t)(*param / period_ns);
}

static void round_timing(dk_stepgen *sg, dk_stepgen_params *p)
{
    int64_t period = sg->base_period_ns;
    if (period != sg->rounded_for_ns) {  /* new base period: re-round everything */
        sg->rounded_for_ns = period;
        sg->old_steplen = sg->old_stepspace = sg->old_dirsetup = sg->old_dirhold = UNSEEN;
    }
    if (sg->step_type != 0) {
        p->dirsetup = 0;       /* not a parameter of types 1 and 2 */
        if (sg->step_type == 2)
            p->stepspace = 0;  /* nor stepspace of type 2 */
    }
    if (p->steplen != sg->old_steplen && p->steplen == 0)
        p->steplen = 1;  /* a step must be high for at least one period */
    take_timing(&p->steplen, &sg->old_steplen, &sg->step_len, period);
    take_timing(&p->stepspace, &sg->old_stepspace, &sg->step_space, period);
    take_timing(&p->dirsetup, &sg->old_dirsetup, &sg->dir_setup, period);
    /* a reversal of step/dir or up/down needs a gap: dirhold + dirsetup may not both be
       zero (type 2 may reverse as soon as the state has lasted steplen) */
    if (p->dirhold != sg->old_dirhold && (uint32_t)(p->dirhold + p->dirsetup) == 0
        && sg->step_type < 2)
        p->dirhold = 1;
    take_timing(&p->dirhold, &sg->old_dirhold, &sg->dir_hold, period);
}

static void check_scale(dk_stepgen_params *p)
{
    /* a (near) zero scale would divide by zero: LinuxCNC puts 1 instead */
    if (p->position_scale < 1e-20 && p->position_scale > -1e-20)
        p->position_scale = 1.0;
}

/* The step-rate ceiling lowered to maxvel, with maxvel clamped to the ceiling (not
   refused: LinuxCNC prints a warning and clamps).  Steps per second. */
static double frequency_limit(dk_stepgen_params *p)
{
    double max_freq = 1.0 / ((double)((int64_t)p->steplen + p->stepspace) * 0.000000001);
    double scale = fabs(p->position_scale);
    if (p->maxvel <= 0.0) {
        p->maxvel = 0.0;
    } else if (p->maxvel * scale > max_freq) {
        p->maxvel = max_freq / scale;
    } else {
        max_freq = p->maxvel * scale;
    }
    return max_freq;
}

/* Likewise maxaccel against full speed in one servo period.  Steps per second^2. */
static double accel_limit(dk_stepgen_params *p, double max_freq, double recip_dt)
{
    double max_ac = max_freq * recip_dt;
    double scale = fabs(p->position_scale);
    if (p->maxaccel <= 0.0) {
        p->maxaccel = 0.0;
    } else if (p->maxaccel * scale > max_ac) {
        p->maxaccel = max_ac / scale;
    } else {
        max_ac = p->maxaccel * scale;
    }
    return max_ac;
}

/* Position mode: the velocity (steps/s) for the next servo period.  Ramp at max_ac
   towards the command's velocity, choosing the ramp's direction by the position error
   expected when the velocities match; once they can match within the period, add a
   correction of half the remaining error per period. */
static double follow(const dk_stepgen *sg, double pos_cmd, double vel_cmd, double max_freq,
                     double max_ac, double dt, double recip_dt)
{
    double curr_pos = (double)(sg->accum - HALF_COUNT) * (1.0 / (double)ONE_COUNT);
    double curr_vel = sg->freq;
    double match_ac = vel_cmd > curr_vel ? max_ac : -max_ac;
    double match_time = (vel_cmd - curr_vel) / match_ac;
    double est_out = curr_pos + (vel_cmd + curr_vel) * 0.5 * match_time;
    /* the command lags the output by one and a half servo periods */
    double est_err = est_out - (pos_cmd + vel_cmd * (match_time - 1.5 * dt));
    double new_vel;
    if (match_time < dt) {
        if (fabs(est_err) < 0.0001) {
            new_vel = vel_cmd;
        } else {
            new_vel = vel_cmd - 0.5 * est_err * recip_dt;
            if (new_vel > curr_vel + max_ac * dt)
                new_vel = curr_vel + max_ac * dt;
            else if (new_vel < curr_vel - max_ac * dt)
                new_vel = curr_vel - max_ac * dt;
        }
    } else {
        /* ramping the other way for one period moves the final position by dp */
        double dp = -2.0 * match_ac * dt * match_time;
        if (fabs(est_err + dp * 2.0) < fabs(est_err))
            match_ac = -match_ac;
        new_vel = curr_vel + match_ac * dt;
    }
    if (new_vel > max_freq)
        new_vel = max_freq;
    else if (new_vel < -max_freq)
        new_vel = -max_freq;
    return new_vel;
}

int dk_stepgen_update_freq(dk_stepgen *sg, dk_stepgen_params *params, double position_cmd,
                           int enable, int64_t servo_period_ns)
{
    if (sg == NULL || params == NULL || servo_period_ns <= 0 || !isfinite(position_cmd)
        || !isfinite(params->position_scale) || !isfinite(params->maxvel)
        || !isfinite(params->maxaccel) || sg->base_period_ns <= 0 || sg->step_type < 0
        || sg->step_type > 2)
        return -DK_BAD_ARGUMENT;
    double dt = (double)servo_period_ns * 0.000000001;
    double recip_dt = 1.0 / dt;
    double periodfp = (double)sg->base_period_ns * 0.000000001;
    double freqscale = (double)ONE_COUNT * periodfp;  /* Hz -> accum units per period */
    check_scale(params);
    round_timing(sg, params);
    double pos_cmd = position_cmd * params->position_scale;
    if (!enable) {
        /* stand still, and track the command so enabling does not jump */
        sg->old_pos_cmd = pos_cmd;
        sg->freq = 0.0;
        sg->addval = sg->target_addval = 0;
        return DK_OK;
    }
    double max_freq = frequency_limit(params);
    double max_ac = accel_limit(params, max_freq, recip_dt);
    double vel_cmd = (pos_cmd - sg->old_pos_cmd) * recip_dt;
    sg->old_pos_cmd = pos_cmd;
    sg->freq = follow(sg, pos_cmd, vel_cmd, max_freq, max_ac, dt, recip_dt);
    sg->target_addval = (int64_t)(sg->freq * freqscale);
    sg->deltalim = (int64_t)(max_ac * (freqscale * periodfp));
    return DK_OK;
}

/* addval one base period nearer its target, by at most deltalim; a reversal while
   the last step's timers run freezes the accumulator until they have run out. */
static int64_t ramped(int64_t old, int64_t target, int64_t lim)
{
    if (lim != 0 && target > old + lim)
        return old + lim;
    if (lim != 0 && target < old - lim)
        return old - lim;
    return target;
}

static void ramp(dk_stepgen *sg)
{
    int64_t old = sg->addval;
    int64_t next = ramped(old, sg->target_addval, sg->deltalim);
    sg->addval = next;
    if ((next >= 0) != (old >= 0) && sg->timer_reverse != 0)
        sg->hold_dds = 1;
}

/* Once dirhold has passed, dir follows addval's sign (0 keeps it).  A change of the
   dir pin starts the dirsetup wait: done here, before the accumulator moves, so that
   no step can come in the same period (this is where we are stricter than LinuxCNC,
   which updates dir after the accumulator and relies on its reversal timer alone). */
static void follow_direction(dk_stepgen *sg)
{
    int32_t dir = sg->curr_dir;
    if (sg->timer_dir != 0)
        return;
    if (sg->addval > 0)
        dir = 1;
    else if (sg->addval < 0)
        dir = -1;
    if ((dir < 0) != (sg->curr_dir < 0))
        sg->timer_setup = sg->dir_setup;
    sg->curr_dir = dir;
}

/* Quadrature's pins: A B = 10, 11, 01, 00 for states 0..3. */
static void quadrature(int32_t state, uint8_t *a, uint8_t *b)
{
    uint32_t s = (uint32_t)state;
    *a = (uint8_t)((s >> 1) ^ 1u);
    *b = (uint8_t)(((s + 1u) >> 1) & 1u);
}

/* The output pins of types 1 and 2, from those of type 0 (step, dir) and the state. */
static void other_outputs(dk_stepgen *sg)
{
    if (sg->step_type == 1) {  /* up/down: the step pulse on the pin of its direction */
        sg->dir &= sg->step;
        sg->step &= !sg->dir;
    } else {
        quadrature(sg->state, &sg->step, &sg->dir);
    }
}

/* The output pins while no pulse is under way: step/dir low and the direction, up/down
   both low, quadrature by the state. */
static void idle_outputs(const dk_stepgen *sg, uint8_t *step, uint8_t *dir)
{
    if (sg->step_type == 2) {
        quadrature(sg->state, step, dir);
        return;
    }
    *step = 0;
    *dir = sg->step_type == 0 && sg->curr_dir < 0;
}

/* One base period of one channel. */
static void pulse_period(dk_stepgen *sg)
{
    int stepped = 0;
    /* A channel at rest (enabled, no timer running, nothing to ramp to: a joint that
       stands still, the 4th axis of a 3-axis program) keeps everything as it is: the
       general path below would ramp 0 to 0, keep dir, add 0.  What it still does is
       done here, without its dozen tests. */
    if (sg->enable && (sg->timer_step | sg->timer_dir | sg->timer_reverse | sg->timer_setup) == 0
        && !sg->hold_dds && sg->addval == 0 && sg->target_addval == 0 && sg->deltalim >= 0) {
        sg->rawcount = wrap_s32(whole_counts(sg->accum));
        idle_outputs(sg, &sg->step, &sg->dir);
        return;
    }
    if (sg->timer_step > 0)
        sg->timer_step--;
    if (sg->timer_dir > 0)
        sg->timer_dir--;
    if (sg->timer_reverse > 0 && --sg->timer_reverse == 0)
        sg->hold_dds = 0;
    if (sg->timer_setup > 0)
        sg->timer_setup--;
    if (!sg->hold_dds && sg->enable)
        ramp(sg);
    follow_direction(sg);
    if (!sg->hold_dds && sg->timer_setup == 0 && sg->enable) {
        int64_t before = sg->accum;
        sg->accum += sg->addval;
        stepped = ((before ^ sg->accum) & ONE_COUNT) != 0;  /* the pickoff bit toggled */
        sg->rawcount = wrap_s32(whole_counts(sg->accum));
    }
    if (stepped) {
        sg->timer_step = sg->step_len;
        sg->timer_dir = sg->step_len + sg->dir_hold;
        sg->timer_reverse = sg->timer_dir + sg->dir_setup;
        /* the quadrature state: counts mod 4 (a step is one count in curr_dir) */
        sg->state = (int32_t)((uint32_t)(sg->state + sg->curr_dir) & 3u);
    }
    sg->step = sg->timer_step != 0;
    sg->dir = sg->curr_dir < 0;
    if (sg->step_type != 0)  /* type 0 tests this alone */
        other_outputs(sg);
}

int dk_stepgen_make_pulses(dk_stepgen *channels, ptrdiff_t n_channels,
                           ptrdiff_t n_base_periods, int64_t base_period_ns,
                           uint8_t *out_step, uint8_t *out_dir)
{
    if (channels == NULL || n_channels < 0 || n_base_periods < 0 || base_period_ns <= 0)
        return -DK_BAD_ARGUMENT;
    for (ptrdiff_t c = 0; c < n_channels; c++) {
        if (channels[c].step_type < 0 || channels[c].step_type > 2)
            return -DK_BAD_ARGUMENT;
    }
    for (ptrdiff_t c = 0; c < n_channels; c++)
        channels[c].base_period_ns = base_period_ns;  /* update_freq scales by it */
    for (ptrdiff_t k = 0; k < n_base_periods; k++) {
        for (ptrdiff_t c = 0; c < n_channels; c++) {
            pulse_period(&channels[c]);
            if (out_step != NULL)
                out_step[k * n_channels + c] = channels[c].step;
            if (out_dir != NULL)
                out_dir[k * n_channels + c] = channels[c].dir;
        }
    }
    return DK_OK;
}

int dk_stepgen_capture_position(const dk_stepgen *sg, dk_stepgen_params *params,
                                int32_t *counts, double *position_fb)
{
    if (sg == NULL || params == NULL)
        return -DK_BAD_ARGUMENT;
    check_scale(params);
    if (counts != NULL)
        *counts = wrap_s32(whole_counts(sg->accum));
    if (position_fb != NULL) {
        /* as LinuxCNC: one reciprocal, then a product (not a quotient) */
        double scale_recip = (1.0 / (double)ONE_COUNT) / params->position_scale;
        *position_fb = (double)(sg->accum - HALF_COUNT) * scale_recip;
    }
    return DK_OK;
}

/* -- the HAL functions: every channel in one call, through the pins' pointers ------ */

static int pins_ok(const dk_stepgen_hal *s)
{
    if (s == NULL || s->n_channels < 0 || (s->n_channels > 0
        && (s->channels == NULL || s->params == NULL || s->pins == NULL)))
        return 0;
    for (ptrdiff_t c = 0; c < s->n_channels; c++) {
        const dk_stepgen_pins *p = &s->pins[c];
        if (!p->enable || !p->position_cmd || !p->position_fb || !p->counts || !p->step
            || !p->dir)
            return 0;
    }
    return 1;
}

/* make-pulses runs every base period: it checks only the three pins it uses (the
   servo-rate functions check them all), and only when they may have changed
   (pulse_pins_checked 0). */
static int pulse_pins_ok(const dk_stepgen_hal *s)
{
    if (s == NULL || s->n_channels < 0 || (s->n_channels > 0
        && (s->channels == NULL || s->pins == NULL)))
        return 0;
    for (ptrdiff_t c = 0; c < s->n_channels; c++) {
        const dk_stepgen_pins *p = &s->pins[c];
        if (!p->enable || !p->step || !p->dir)
            return 0;
    }
    return 1;
}

int dk_stepgen_make_pulses_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_stepgen_hal *s = arg;
    (void)now_ns;
    if (s == NULL || period_ns <= 0)
        return -DK_BAD_ARGUMENT;
    if (!s->pulse_pins_checked) {
        if (!pulse_pins_ok(s))
            return -DK_BAD_ARGUMENT;
        s->pulse_pins_checked = 1;
    }
    dk_stepgen *channels = s->channels;
    const dk_stepgen_pins *pins = s->pins;
    for (ptrdiff_t c = 0, n = s->n_channels; c < n; c++) {
        dk_stepgen *sg = &channels[c];
        const dk_stepgen_pins *p = &pins[c];
        sg->base_period_ns = period_ns;  /* update_freq scales by it */
        sg->enable = *p->enable;
        pulse_period(sg);
        *p->step = sg->step;  /* or up/down, phase-A/phase-B */
        *p->dir = sg->dir;
    }
    return DK_OK;
}

/* The ticks a channel cannot be quiet for: a step pulse is under way (its pin falls
   when it ends) or a reversal waits (dirsetup, or the accumulator held); 0 when
   neither.  The direction's hold and the reversal's timer after a step only count
   down while the pins stay as they are: a tick of theirs is quiet where dir keeps the
   accumulator's sign (quiet_ticks), and passing it counts them down. */
static ptrdiff_t busy_ticks(const dk_stepgen *sg)
{
    int32_t t = sg->timer_step;
    if (sg->timer_setup > t)
        t = sg->timer_setup;
    if (t > 0 || sg->hold_dds)
        return t > 0 ? t : 1;
    return 0;
}

/* The ticks, at most 'most', that the accumulator at 'accum' moves by 'a' a tick
   (0 < |a| < ONE_COUNT) before it crosses a multiple of ONE_COUNT: a step. */
static ptrdiff_t ticks_before_step(int64_t accum, int64_t a, ptrdiff_t most)
{
    int64_t floor_at = whole_counts(accum) * ONE_COUNT;
    int64_t before = a > 0 ? (floor_at + ONE_COUNT - accum - 1) / a : (accum - floor_at) / -a;
    return before < most ? (ptrdiff_t)before : most;
}

/* The ticks, at most 'most', that a channel ramping addval to its target (deltalim a
   tick, as ramp does) runs before one of them would do more than move addval, the
   accumulator and the dir/reverse timers: a step, a change of direction, the
   accumulator held for a reversal, or a rate of a count a tick or more. */
static ptrdiff_t ramp_quiet_ticks(const dk_stepgen *sg, ptrdiff_t most)
{
    int64_t a = sg->addval, accum = sg->accum, target = sg->target_addval, lim = sg->deltalim;
    ptrdiff_t k = 0;
    if (lim >= 0 && target < ONE_COUNT && target > -ONE_COUNT
        && ((a > 0 && target > 0 && sg->curr_dir == 1) || (a < 0 && target < 0 && sg->curr_dir == -1))) {
        /* addval ramps between a and its target, of the channel's direction: no
           reversal or change of dir can come, only a step */
        for (; k < most && a != target; k++) {
            a = ramped(a, target, lim);
            if (((accum ^ (accum + a)) & ONE_COUNT) != 0)
                return k;
            accum += a;
        }
        return k + ticks_before_step(accum, a, most - k);
    }
    int32_t timer_dir = sg->timer_dir, timer_reverse = sg->timer_reverse;
    for (; k < most; k++) {
        if (timer_dir > 0)
            timer_dir--;
        if (timer_reverse > 0)
            timer_reverse--;
        int64_t next = ramped(a, target, lim);
        if ((next >= 0) != (a >= 0) && timer_reverse != 0)
            break;  /* ramp would hold the accumulator */
        if (timer_dir == 0 && ((next > 0 && sg->curr_dir != 1) || (next < 0 && sg->curr_dir != -1)))
            break;  /* follow_direction would change dir */
        if (next >= ONE_COUNT || next <= -ONE_COUNT)
            break;
        if (((accum ^ (accum + next)) & ONE_COUNT) != 0)
            break;  /* a step */
        a = next;
        accum += next;
    }
    return k;
}

/* The ticks before channel sg's next step, at most 'most', when every one of them
   would leave its pins (step, dir: as *step, *dir hold now) and its state as they are
   but for the accumulator; 0 when the next tick may do more, -k when none of the next
   k can be quiet. */
static ptrdiff_t quiet_ticks(const dk_stepgen *sg, int enable, _Bool step, _Bool dir,
                             ptrdiff_t most)
{
    ptrdiff_t busy = busy_ticks(sg);
    if (busy > 0)
        return -busy;
    int64_t a = sg->addval;
    if ((a > 0 && sg->curr_dir != 1) || (a < 0 && sg->curr_dir != -1))
        return 0;  /* follow_direction would change dir */
    /* the pins the tick would write */
    uint8_t idle_step, idle_dir;
    idle_outputs(sg, &idle_step, &idle_dir);
    if (idle_step != sg->step || idle_dir != sg->dir || idle_step != step || idle_dir != dir)
        return 0;
    if (!enable)
        return most;  /* the accumulator waits: nothing moves */
    if (sg->rawcount != wrap_s32(whole_counts(sg->accum)))
        return 0;
    if (a >= ONE_COUNT || a <= -ONE_COUNT)
        return 0;  /* (more than a count a tick: not a rate stepgen makes) */
    if (sg->target_addval != a || sg->deltalim < 0)  /* (a negative deltalim moves even
                                                          an addval at its target) */
        return ramp_quiet_ticks(sg, most);
    if (a == 0)
        return most;
    /* a step is the tick at which accum crosses a multiple of ONE_COUNT */
    return ticks_before_step(sg->accum, a, most);
}

ptrdiff_t dk_stepgen_make_pulses_quiet(void *arg, int64_t now_ns, int64_t period_ns,
                                       ptrdiff_t most)
{
    const dk_stepgen_hal *s = arg;
    (void)now_ns;
    if (s == NULL || !s->pulse_pins_checked || period_ns <= 0 || most <= 0)
        return 0;  /* the function's own tick checks (and fails) */
    for (ptrdiff_t c = 0, n = s->n_channels; c < n && most > 0; c++) {
        const dk_stepgen_pins *p = &s->pins[c];
        most = quiet_ticks(&s->channels[c], *p->enable, *p->step, *p->dir, most);
    }
    return most;  /* (0 or -k from the first channel that is not quiet) */
}

void dk_stepgen_make_pulses_pass(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t n)
{
    dk_stepgen_hal *s = arg;
    (void)now_ns;
    if (s == NULL || n <= 0)
        return;
    for (ptrdiff_t c = 0; c < s->n_channels; c++) {
        dk_stepgen *sg = &s->channels[c];
        sg->base_period_ns = period_ns;
        sg->enable = *s->pins[c].enable;
        /* the timers a quiet tick may still run (busy_ticks), as n ticks count them
           down; the reversal's end frees an accumulator that was not held */
        if (sg->timer_dir > 0)
            sg->timer_dir = sg->timer_dir > n ? sg->timer_dir - (int32_t)n : 0;
        if (sg->timer_reverse > 0)
            sg->timer_reverse = sg->timer_reverse > n ? sg->timer_reverse - (int32_t)n : 0;
        if (!sg->enable)
            continue;
        if (sg->target_addval == sg->addval && sg->deltalim >= 0) {
            sg->accum += (int64_t)n * sg->addval;
            continue;
        }
        /* a ramp (ramp_quiet_ticks): addval and the accumulator tick by tick */
        for (ptrdiff_t k = 0; k < n; k++) {
            sg->addval = ramped(sg->addval, sg->target_addval, sg->deltalim);
            sg->accum += sg->addval;
        }
    }
}

/* Whether the stepgen holds: a channel has faulted. */
static int holding(const dk_stepgen_hal *s)
{
    for (ptrdiff_t c = 0; c < s->n_channels; c++) {
        if (s->channels[c].fault != DK_STEPGEN_FAULT_NONE)
            return 1;
    }
    return 0;
}

static int usable_scale(double scale)
{
    return isfinite(scale) && !(scale < 1e-20 && scale > -1e-20);
}

/* The first of a channel's inputs update-freq cannot follow, DK_STEPGEN_FAULT_NONE
   when it can follow them all; *value gets it. */
static int32_t unusable(double position_cmd, const dk_stepgen_params *p, double *value)
{
    if (!isfinite(position_cmd)) {
        *value = position_cmd;
        return DK_STEPGEN_FAULT_COMMAND;
    }
    if (!usable_scale(p->position_scale)) {
        *value = p->position_scale;
        return DK_STEPGEN_FAULT_SCALE;
    }
    if (!isfinite(p->maxvel)) {
        *value = p->maxvel;
        return DK_STEPGEN_FAULT_MAXVEL;
    }
    if (!isfinite(p->maxaccel)) {
        *value = p->maxaccel;
        return DK_STEPGEN_FAULT_MAXACCEL;
    }
    return DK_STEPGEN_FAULT_NONE;
}

static void record_fault(dk_stepgen *sg, int32_t fault, double value, int64_t now_ns)
{
    if (sg->fault != DK_STEPGEN_FAULT_NONE)
        return;
    sg->fault = fault;
    sg->fault_value = value;
    sg->fault_ns = now_ns;
}

/* Every channel stopped where it is: no frequency, nothing to ramp to. */
static void hold(dk_stepgen_hal *s)
{
    for (ptrdiff_t c = 0; c < s->n_channels; c++) {
        dk_stepgen *sg = &s->channels[c];
        sg->freq = 0.0;
        sg->addval = sg->target_addval = 0;
    }
}

int dk_stepgen_update_freq_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_stepgen_hal *s = arg;
    if (!pins_ok(s) || period_ns <= 0)
        return -DK_BAD_ARGUMENT;
    for (ptrdiff_t c = 0; c < s->n_channels; c++) {
        /* all channels checked first: a channel that cannot follow stops them all
           before any is changed (they drive one machine) */
        double value = 0.0;
        int32_t fault = unusable(*s->pins[c].position_cmd, &s->params[c], &value);
        if (fault != DK_STEPGEN_FAULT_NONE)
            record_fault(&s->channels[c], fault, value, now_ns);
    }
    if (holding(s)) {
        hold(s);
        return DK_OK;
    }
    for (ptrdiff_t c = 0; c < s->n_channels; c++) {
        int rc = dk_stepgen_update_freq(&s->channels[c], &s->params[c], *s->pins[c].position_cmd,
                                        *s->pins[c].enable, period_ns);
        if (rc < 0)
            return rc;
    }
    return DK_OK;
}

int dk_stepgen_capture_position_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_stepgen_hal *s = arg;
    (void)period_ns;
    if (!pins_ok(s))
        return -DK_BAD_ARGUMENT;
    for (ptrdiff_t c = 0; c < s->n_channels; c++) {
        double scale = s->params[c].position_scale;
        double *fb = s->pins[c].position_fb;
        if (!usable_scale(scale)) {
            record_fault(&s->channels[c], DK_STEPGEN_FAULT_SCALE, scale, now_ns);
            hold(s);
            if (!isfinite(scale))
                fb = NULL;  /* no position from it: position-fb keeps its last value */
        }
        int rc = dk_stepgen_capture_position(&s->channels[c], &s->params[c],
                                             s->pins[c].counts, fb);
        if (rc < 0)
            return rc;
    }
    return DK_OK;
}
