/*
 * dk_canon_text.c - canonical motion calls as text, as LinuxCNC's rs274 -g prints them.
 *
 * A program's output is mostly STRAIGHT_TRAVERSE, STRAIGHT_FEED and ARC_FEED lines of
 * six to twelve numbers, and formatting those numbers one Python % at a time was most
 * of `deltakins canon`'s time: here a batch of lines is one call.
 */
#include <math.h>
#include <stdio.h>

#include "dk_canon_text.h"

/* (a function, not a table of pointers: the C core keeps no data of its own) */
static const char *call_name(int kind)
{
    switch (kind) {
    case DK_CANON_TRAVERSE: return "STRAIGHT_TRAVERSE";
    case DK_CANON_FEED: return "STRAIGHT_FEED";
    default: return "ARC_FEED";
    }
}

/* snprintf's result as the space it took, or -1 when it did not fit. */
static ptrdiff_t took(int written, ptrdiff_t room)
{
    return written < 0 || written >= room ? -1 : written;
}

/* "%.4f" of x without printf where the rounding is certain: x * 10^4 (one rounding)
   is at most half an ulp from the exact product, so where its fraction is further than
   an ulp from a half, the whole number nearest the exact product is the nearest to it;
   anywhere else (a near tie, a large value, NaN, inf) printf, which rounds exactly. */
static ptrdiff_t fixed4_text(char *out, ptrdiff_t room, double x)
{
    double r = fabs(x) * 10000.0;
    if (!(r < 1e15))
        return -2;
    double q = floor(r), f = r - q;
    double ulp = nextafter(r, INFINITY) - r;
    if (fabs(f - 0.5) <= 2.0 * ulp)
        return -2;
    long long digits = (long long)q + (f > 0.5);
    char tmp[32];
    int n = 0;
    for (int d = 0; d < 4; d++, digits /= 10)
        tmp[n++] = (char)('0' + digits % 10);
    tmp[n++] = '.';
    do {
        tmp[n++] = (char)('0' + digits % 10);
        digits /= 10;
    } while (digits > 0);
    if (signbit(x))  /* as Python: -0.0 and -0.00001 print "-0.0000" */
        tmp[n++] = '-';
    if (n >= room)
        return -1;
    for (int i = 0; i < n; i++)
        out[i] = tmp[n - 1 - i];
    out[n] = '\0';
    return n;
}

static ptrdiff_t value_text(char *out, ptrdiff_t room, double x, int whole, int first)
{
    ptrdiff_t at = 0;
    if (!first) {
        if (room < 3)
            return -1;
        out[0] = ',';
        out[1] = ' ';
        out[2] = '\0';
        at = 2;
    }
    ptrdiff_t w;
    if (whole)
        w = took(snprintf(out + at, (size_t)(room - at), "%lld", (long long)x), room - at);
    else if (isnan(x))  /* Python prints every NaN "nan" (printf may print "-nan") */
        w = took(snprintf(out + at, (size_t)(room - at), "nan"), room - at);
    else if ((w = fixed4_text(out + at, room - at, x)) == -2)
        w = took(snprintf(out + at, (size_t)(room - at), "%.4f", x), room - at);
    return w < 0 ? -1 : at + w;
}

static int bad_line(int kind, int count)
{
    if (kind < DK_CANON_TRAVERSE || kind > DK_CANON_ARC)
        return 1;
    return count < (kind == DK_CANON_ARC ? 6 : 1) || count > DK_CANON_MAX_VALUES;
}

ptrdiff_t dk_canon_lines(const int *kinds, const long long *n_words, const int *counts,
                         ptrdiff_t n_lines, const double *values, long long first_number,
                         char *out, ptrdiff_t capacity)
{
    if (kinds == NULL || n_words == NULL || counts == NULL || values == NULL || out == NULL
        || n_lines < 0 || capacity <= 0)
        return -DK_BAD_ARGUMENT;
    for (ptrdiff_t k = 0; k < n_lines; k++) {
        if (bad_line(kinds[k], counts[k]))
            return -DK_BAD_ARGUMENT;
    }
    ptrdiff_t len = 0, v = 0;
    out[0] = '\0';
    for (ptrdiff_t k = 0; k < n_lines; k++) {
        long long number = first_number + k;
        const char *name = call_name(kinds[k]);
        ptrdiff_t w = n_words[k] < 0
            ? took(snprintf(out + len, (size_t)(capacity - len), "%5lld N..... %s(", number,
                            name), capacity - len)
            : took(snprintf(out + len, (size_t)(capacity - len), "%5lld N%-6lld%s(", number,
                            n_words[k], name), capacity - len);
        if (w < 0)
            return -DK_OUT_OF_RANGE;
        len += w;
        for (int i = 0; i < counts[k]; i++, v++) {
            int whole = kinds[k] == DK_CANON_ARC && i == 4;
            w = value_text(out + len, capacity - len, values[v], whole, i == 0);
            if (w < 0)
                return -DK_OUT_OF_RANGE;
            len += w;
        }
        w = took(snprintf(out + len, (size_t)(capacity - len), ")\n"), capacity - len);
        if (w < 0)
            return -DK_OUT_OF_RANGE;
        len += w;
    }
    return len;
}
