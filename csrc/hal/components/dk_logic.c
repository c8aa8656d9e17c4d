/*
 * dk_logic.c - small HAL components in C: LinuxCNC's logic gates, and a part sensor
 * on a conveyor (simulated time: when the next part arrives, how long it is seen).
 */
#include <math.h>
#include <stdint.h>

#include "dk_logic.h"

int dk_logic_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_logic *g = arg;
    (void)now_ns;
    (void)period_ns;
    if (g == NULL || g->in0 == NULL || g->out == NULL
        || (g->op != DK_LOGIC_NOT && g->in1 == NULL))
        return -DK_BAD_ARGUMENT;
    _Bool a = *g->in0;
    switch (g->op) {
    case DK_LOGIC_AND2:
        *g->out = a && *g->in1;
        return DK_OK;
    case DK_LOGIC_OR2:
        *g->out = a || *g->in1;
        return DK_OK;
    case DK_LOGIC_XOR2:
        *g->out = a != *g->in1;
        return DK_OK;
    case DK_LOGIC_NOT:
        *g->out = !a;
        return DK_OK;
    default:
        return -DK_BAD_ARGUMENT;
    }
}

static int32_t clamp_s32(int64_t n)
{
    return n > INT32_MAX ? INT32_MAX : (int32_t)n;
}

static _Bool partsensor_params_ok(const dk_partsensor *p)
{
    return isfinite(p->first) && p->first >= 0 && isfinite(p->interval) && p->interval >= 0
           && isfinite(p->hold) && p->hold >= 0 && p->max_parts >= 0;
}

/* Whether the next part is due by now_ns (ns compared as doubles: exact below 2^53). */
static _Bool part_due(const dk_partsensor *p, int64_t now_ns)
{
    if (p->arrived > 0 && p->interval == 0)
        return 0;  /* one part only */
    if (p->max_parts > 0 && p->arrived >= p->max_parts)
        return 0;
    double due_ns = (p->first + (double)p->arrived * p->interval) * 1e9;
    return (double)now_ns >= due_ns - 0.5;
}

int dk_partsensor_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_partsensor *p = arg;
    (void)period_ns;
    if (p == NULL || p->out == NULL || p->pick == NULL || p->enable == NULL
        || p->parts == NULL || p->picked == NULL || p->missed == NULL)
        return -DK_BAD_ARGUMENT;
    if (!partsensor_params_ok(p)) {
        p->fault = DK_PARTSENSOR_BAD_PARAMS;
        return DK_OK;  /* holds: no part comes or goes on times that mean nothing */
    }
    p->fault = 0;
    _Bool pick = *p->pick;
    _Bool picked = pick && !p->last_pick;
    p->last_pick = pick;
    if (!p->present) {
        if (*p->enable && part_due(p, now_ns)) {
            p->present = 1;
            p->arrived_ns = now_ns;
            p->arrived++;
        }
    } else if (picked) {
        p->present = 0;
        p->n_picked++;
    } else if (p->hold > 0 && (double)(now_ns - p->arrived_ns) >= p->hold * 1e9 - 0.5) {
        p->present = 0;
        p->n_missed++;
    }
    *p->out = p->present;
    *p->parts = clamp_s32(p->arrived);
    *p->picked = clamp_s32(p->n_picked);
    *p->missed = clamp_s32(p->n_missed);
    return DK_OK;
}
