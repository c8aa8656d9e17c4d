/*
 * dk_driver.c - stepper drivers behind the emulated parallel port.
 *
 * A step/dir driver (DRV8825, A4988, TB6600...) samples nothing: it reacts to edges.
 * So the model is event driven: the port calls dk_driver_on_change at every write
 * that changes a line, with its exact time (a reset lands reset-time after its write,
 * inside the base period), and each driver looks at its two lines.  That is what
 * makes the timing checks exact to the ns, independent of the base period.
 */
#include "dk_driver.h"
#include "dk_parport.h"

/* static, so that the port's on_change (every line change) has it inline */
static int line_bit(uint32_t pin)
{
    if (pin >= 2 && pin <= 9)
        return (int)pin - 2;
    switch (pin) {
    case 1: return 8;
    case 14: return 9;
    case 16: return 10;
    case 17: return 11;
    default: return -1;
    }
}

int dk_parport_line_bit(uint32_t pin)
{
    return line_bit(pin);
}

int dk_driver_init(dk_driver *d)
{
    if (d == NULL)
        return -DK_BAD_ARGUMENT;
    *d = (dk_driver){0};
    d->scale = 1.0;
    d->min_high = d->min_low = 1900;  /* DRV8825 datasheet: STEP high, low >= 1.9 us */
    d->dir_setup = d->dir_hold = 650; /* DIR set-up and hold around STEP's rise */
    return DK_OK;
}

static void edge_of_dir(dk_driver *d, int64_t t)
{
    if (d->seen_rise && t - d->t_rise < (int64_t)d->dir_hold)
        d->hold_violations++;
    d->t_dir = t;
    d->seen_dir = 1;
}

static void rising_step(dk_driver *d, int64_t t)
{
    if (d->seen_fall && t - d->t_fall < (int64_t)d->min_low)
        d->short_low++;
    if (d->seen_dir && t - d->t_dir < (int64_t)d->dir_setup)
        d->setup_violations++;
    if (d->seen_rise) {
        int64_t interval = t - d->t_rise;
        if (interval > 0 && (d->min_interval == 0 || interval < d->min_interval)) {
            d->min_interval = interval;
            d->peak_rate = 1e9 / (double)interval;
        }
    }
    d->count += d->dir != d->dir_invert ? -1 : 1;
    d->t_rise = t;
    d->seen_rise = 1;
}

static void falling_step(dk_driver *d, int64_t t)
{
    if (t - d->t_rise < (int64_t)d->min_high)
        d->short_high++;
    d->t_fall = t;
    d->seen_fall = 1;
}

void dk_driver_on_change(void *arg, int64_t time_ns, uint32_t wire)
{
    dk_driver_bank *bank = arg;
    if (bank == NULL || bank->n_drivers < 0 || (bank->n_drivers > 0 && bank->drivers == NULL))
        return;
    /* after a setp or a link (which unplan the bank) every driver's pins are written;
       otherwise only those of the drivers whose lines changed: the others' counts,
       position and violations are what their pins hold already */
    _Bool refresh = !bank->planned;
    if (refresh) {
        for (ptrdiff_t k = 0; k < bank->n_drivers; k++) {
            dk_driver *d = &bank->drivers[k];
            d->step_bit = line_bit(d->step_pin);
            d->dir_bit = line_bit(d->dir_pin);
        }
        bank->planned = 1;
    }
    for (ptrdiff_t k = 0; k < bank->n_drivers; k++) {
        dk_driver *d = &bank->drivers[k];
        int step_bit = d->step_bit;
        int dir_bit = d->dir_bit;
        if (step_bit < 0 || dir_bit < 0) {
            bank->bad_pins++;
            continue;
        }
        _Bool dir = (wire >> dir_bit) & 1, step = (wire >> step_bit) & 1;
        /* dir first: a dir change in the same write as a rising step is a step with
           no set-up time at all, which is what the driver would see */
        _Bool moved = refresh;
        if (dir != d->dir) {
            d->dir = dir;
            edge_of_dir(d, time_ns);
            moved = 1;
        }
        if (step != d->step) {
            d->step = step;
            if (step)
                rising_step(d, time_ns);
            else
                falling_step(d, time_ns);
            moved = 1;
        }
        if (moved && bank->pins != NULL) {
            const dk_driver_pins *p = &bank->pins[k];
            double scale = d->scale != 0.0 ? d->scale : 1.0;
            if (p->counts != NULL)
                *p->counts = (int32_t)(uint32_t)(uint64_t)d->count;
            if (p->position_fb != NULL)
                *p->position_fb = (double)d->count / scale;
            if (p->violations != NULL)
                *p->violations = d->short_high + d->short_low + d->setup_violations
                                 + d->hold_violations;
        }
    }
}
