/*
 * dk_gcode.c - the G-code interpreter's fast path: runs of plain motion lines.
 *
 * Most lines of a real program are "G1 X.. Y.. Z.." or "G2 X.. Y.. I.. J..": no
 * comments, parameters, expressions or O-words.  This reads such lines and computes
 * their canonical commands with exactly the arithmetic of the Python interpreter
 * (src/deltakins/gcode/interp.py), which handles every other line and every error: at
 * the first line this code is not sure of, it stops and hands over.  Among those: any
 * byte that is not part of a plain word (a NUL does not end the line here), and a line
 * whose commands would carry a value that is not finite (the interpreter refuses it).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "dk_gcode.h"

#define PI_2 1.57079632679489661923

double dk_hypot(double a, double b) { return hypot(a, b); }

/* long double arithmetic, as LinuxCNC's: (x * pi) / 180 and (r * 180) / pi, rounded
   to double once, at the end */
#define PI_L 3.14159265358979323846264338327950288L

double dk_sin_deg(double x) { return (double)sinl((long double)x * PI_L / 180.0L); }
double dk_cos_deg(double x) { return (double)cosl((long double)x * PI_L / 180.0L); }
double dk_tan_deg(double x) { return (double)tanl((long double)x * PI_L / 180.0L); }
double dk_asin_deg(double x) { return (double)(asinl((long double)x) * 180.0L / PI_L); }
double dk_acos_deg(double x) { return (double)(acosl((long double)x) * 180.0L / PI_L); }

double dk_atan2_deg(double y, double x)
{
    return (double)(atan2l((long double)y, (long double)x) * 180.0L / PI_L);
}

int dk_arc_center_r(int code, double s1, double s2, double e1, double e2, double radius,
                    double tolerance, double *c1, double *c2)
{
    if (!c1 || !c2)
        return DK_ARC_BAD_ARGUMENT;
    if (e1 == s1 && e2 == s2)
        return DK_ARC_SAME_POINT;
    double r = fabs(radius);
    double m1 = (e1 + s1) / 2.0, m2 = (e2 + s2) / 2.0;
    double half = hypot(m1 - e1, m2 - e2);
    if (half - r > tolerance)
        return DK_ARC_RADIUS_TOO_SMALL;
    if (half / r > 1.0 - 1e-12)
        half = r;
    double theta = atan2(e2 - s2, e1 - s1);
    theta = ((code == 20 && radius > 0) || (code == 30 && radius < 0)) ? theta - PI_2
                                                                         : theta + PI_2;
    double offset = r * cos(asin(half / r));
    *c1 = m1 + offset * cos(theta);
    *c2 = m2 + offset * sin(theta);
    return DK_ARC_OK;
}

/* The words of one plain line. */
typedef struct plain_words {
    double v[26];
    unsigned have;  /* bit (letter - 'a') */
    int n;
} plain_words;

#define HAS(w, c) (((w)->have >> ((c) - 'a')) & 1u)

static int plain_letter(char c)
{
    return c == 'g' || c == 'x' || c == 'y' || c == 'z' || c == 'a' || c == 'b' ||
           c == 'c' || c == 'i' || c == 'j' || c == 'k' || c == 'r' || c == 'f';
}

/* Squeeze a line (blanks out, letters folded) and read it; 0 unless plain. */
static int read_plain(const char *line, ptrdiff_t len, plain_words *w)
{
    char buf[260];
    int m = 0;
    if (len > 252)
        return 0;  /* longer than LinuxCNC reads: the interpreter says so */
    for (ptrdiff_t k = 0; k < len; k++) {
        char c = line[k];
        if (c == ' ' || c == '\t' || c == '\r')
            continue;
        if (c >= 'A' && c <= 'Z')
            c = (char)(c - 'A' + 'a');
        if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' || c == '+' ||
              c == '-'))
            return 0;  /* NUL, comments, parameters, other bytes: the interpreter */
        buf[m++] = c;
    }
    buf[m] = '\0';
    w->have = 0;
    w->n = -1;
    int p = 0;
    if (buf[p] == 'n') {
        char *end;
        p++;
        if (!(buf[p] >= '0' && buf[p] <= '9'))
            return 0;
        double v = strtod(buf + p, &end);
        int q = (int)(end - buf);
        for (int t = p; t < q; t++)
            if (!((buf[t] >= '0' && buf[t] <= '9') || buf[t] == '.'))
                return 0;
        if (v > 1e9)
            return 0;
        w->n = (int)v;
        p = q;
    }
    if (buf[p] == '\0')
        return 0;  /* empty or N alone: the full interpreter */
    while (buf[p]) {
        char c = buf[p++];
        if (!plain_letter(c) || HAS(w, c))
            return 0;
        int start = p;
        if (buf[p] == '+' || buf[p] == '-')
            p++;
        int digits = 0, dots = 0;
        while ((buf[p] >= '0' && buf[p] <= '9') || buf[p] == '.') {
            digits += buf[p] != '.';
            dots += buf[p] == '.';
            p++;
        }
        if (!digits || dots > 1 || (buf[p] && !(buf[p] >= 'a' && buf[p] <= 'z')))
            return 0;
        char save = buf[p];
        buf[p] = '\0';
        w->v[c - 'a'] = strtod(buf + start, NULL);
        buf[p] = save;
        w->have |= 1u << (c - 'a');
    }
    return 1;
}

static int all_finite(const double *v, int count)
{
    for (int k = 0; k < count; k++)
        if (!isfinite(v[k]))
            return 0;
    return 1;
}

static void put(dk_gcmd *cmd, int kind, int line, int n, const double *v, int count, int rot)
{
    cmd->kind = kind;
    cmd->line = line;
    cmd->n = n;
    cmd->rotation = rot;
    for (int k = 0; k < 9; k++)
        cmd->v[k] = k < count ? v[k] : 0.0;
}

/* One plain line: its commands into out (at most 2), or 0 if it needs the full
   interpreter (where it is an error, the interpreter says which). */
static int run_plain(dk_gstate *st, const plain_words *w, int line, dk_gcmd *out)
{
    const char axes[6] = {'x', 'y', 'z', 'a', 'b', 'c'};
    int code = st->motion;
    int has_g = HAS(w, 'g');
    if (has_g) {
        double t = floor(w->v['g' - 'a'] * 10.0 + 0.5);
        if (fabs(w->v['g' - 'a'] * 10.0 - t) > 0.001 ||
            !(t == 0.0 || t == 10.0 || t == 20.0 || t == 30.0))
            return 0;
        code = (int)t;
    }
    if (w->have & st->axes_off)
        return 0;
    int has_axes = 0;
    for (int k = 0; k < 6; k++)
        has_axes |= HAS(w, axes[k]);
    int arc = (code == 20 || code == 30) && (has_axes || has_g);
    if ((HAS(w, 'i') || HAS(w, 'j') || HAS(w, 'k') || HAS(w, 'r')) && !arc)
        return 0;
    if (has_axes && (code < 0 || code == 800))
        return 0;
    double feed = st->feed;
    if (HAS(w, 'f')) {
        if (w->v['f' - 'a'] < 0.0)
            return 0;
        feed = w->v['f' - 'a'];
    }
    int moves = code >= 0 && code != 800 && (has_axes || has_g);
    double end[6];
    for (int k = 0; k < 6; k++) {
        end[k] = st->pos[k];
        if (HAS(w, axes[k]))
            end[k] = st->absolute ? w->v[axes[k] - 'a'] : st->pos[k] + w->v[axes[k] - 'a'];
    }
    double arcv[8] = {0.0};  /* first/second end, first/second centre, axis end, a b c */
    int rot = 0;
    if (moves && code == 10 && feed == 0.0)
        return 0;
    if (moves && arc) {
        int p1, p2, p3;
        char o1, o2, other, a1, a2;
        if (st->plane == 170) { p1 = 0; p2 = 1; p3 = 2; o1 = 'i'; o2 = 'j'; other = 'k'; }
        else if (st->plane == 180) { p1 = 2; p2 = 0; p3 = 1; o1 = 'k'; o2 = 'i'; other = 'j'; }
        else { p1 = 1; p2 = 2; p3 = 0; o1 = 'j'; o2 = 'k'; other = 'i'; }
        a1 = axes[p1];
        a2 = axes[p2];
        if (feed == 0.0 || HAS(w, other))
            return 0;
        double s1 = st->pos[p1], s2 = st->pos[p2], e1 = end[p1], e2 = end[p2], c1, c2;
        if (HAS(w, 'r')) {
            if (HAS(w, o1) || HAS(w, o2) || (!HAS(w, a1) && !HAS(w, a2)))
                return 0;
            if (dk_arc_center_r(code, s1, s2, e1, e2, w->v['r' - 'a'], st->arc_tolerance,
                                &c1, &c2) != DK_ARC_OK)
                return 0;
        } else {
            if (!HAS(w, o1) && !HAS(w, o2))
                return 0;
            if (st->ijk_absolute && !(HAS(w, o1) && HAS(w, o2)))
                return 0;  /* G90.1 wants both: the interpreter refuses it */
            double i1 = HAS(w, o1) ? w->v[o1 - 'a'] : 0.0;
            double i2 = HAS(w, o2) ? w->v[o2 - 'a'] : 0.0;
            c1 = st->ijk_absolute ? i1 : s1 + i1;
            c2 = st->ijk_absolute ? i2 : s2 + i2;
            double r1 = hypot(c1 - s1, c2 - s2), r2 = hypot(c1 - e1, c2 - e2);
            /* LinuxCNC's zero radius; a mismatch past the tolerance goes to the
               interpreter, whose own (larger, and relative) limits decide it */
            if (r1 < st->arc_tolerance || r2 < st->arc_tolerance ||
                fabs(r1 - r2) > st->arc_tolerance)
                return 0;
        }
        rot = code == 20 ? -1 : 1;
        double v[8] = {e1, e2, c1, c2, end[p3], end[3], end[4], end[5]};
        memcpy(arcv, v, sizeof v);
    }
    if (!all_finite(end, 6) || !all_finite(arcv, 8) || !all_finite(&feed, 1))
        return 0;  /* out of range: the interpreter says where */
    /* checked: now commit */
    int count = 0;
    if (HAS(w, 'f')) {
        st->feed = feed;
        put(&out[count++], DK_GCMD_FEED_RATE, line, w->n, &feed, 1, 0);
    }
    if (has_g)
        st->motion = code;
    if (moves) {
        if (code == 0)
            put(&out[count++], DK_GCMD_TRAVERSE, line, w->n, end, 6, 0);
        else if (code == 10)
            put(&out[count++], DK_GCMD_FEED, line, w->n, end, 6, 0);
        else
            put(&out[count++], DK_GCMD_ARC, line, w->n, arcv, 8, rot);
        memcpy(st->pos, end, sizeof end);
    }
    return count ? count : -1;  /* -1: a plain line with nothing to say */
}

ptrdiff_t dk_gcode_plain(dk_gstate *st, const char *text, ptrdiff_t len, ptrdiff_t *offset,
                         ptrdiff_t max_lines, dk_gcmd *cmds, ptrdiff_t max_cmds,
                         ptrdiff_t *ncmds)
{
    if (!st || !text || !offset || !cmds || !ncmds || len < 0 || *offset < 0 ||
        *offset > len || max_cmds < 2)
        return -DK_BAD_ARGUMENT;
    ptrdiff_t lines = 0, made = 0, at = *offset;
    while (lines < max_lines && at < len && made + 2 <= max_cmds) {
        const char *nl = memchr(text + at, '\n', (size_t)(len - at));
        ptrdiff_t end = nl ? (ptrdiff_t)(nl - text) : len;
        plain_words w;
        if (!read_plain(text + at, end - at, &w))
            break;
        int got = run_plain(st, &w, (int)lines, cmds + made);
        if (got == 0)
            break;
        if (got > 0)
            made += got;
        lines++;
        at = nl ? end + 1 : len;
    }
    *offset = at;
    *ncmds = made;
    return lines;
}
