/*
 * dk_model.c - the minimal-parameter model: from a chain's parameters (base joint,
 * joint axis, zero offset, arm lengths, platform joint) to the vectors the kernels use.
 */
#include <string.h>

#include "dk_kins.h"
#include "dk_chain.h"

int dk_chain_nominal(dk_chain_params *out, int i, double R, double r,
                     double l1, double l2)
{
    if (!out || i < 0 || i > 2)
        return DK_BAD_ARGUMENT;
    memset(out, 0, sizeof *out);
    out->base_radius = R;
    out->base_angle = 120.0 * i;
    out->l1 = l1;
    out->l2 = l2;
    out->platform_radius = r;
    out->platform_angle = 120.0 * i;
    return DK_OK;
}

static int params_valid(const dk_chain_params *p)
{
    const double *v = &p->base_radius;
    for (size_t k = 0; k < sizeof *p / sizeof(double); k++)
        if (!dk_isfinite(v[k]))
            return 0;
    /* Angles beyond a few turns are typing errors, not geometry. */
    if (fabs(p->base_angle) > 720.0 || fabs(p->platform_angle) > 720.0 ||
        fabs(p->axis_yaw) >= 90.0 || fabs(p->axis_tilt) >= 90.0 ||
        fabs(p->theta_offset) > 180.0)
        return 0;
    for (size_t k = 0; k < sizeof *p / sizeof(double); k++)
        if (fabs(v[k]) > DK_MAX_LENGTH)
            return 0;
    return p->l1 > 0.0 && p->l2 > 0.0 && p->base_radius >= 0.0 &&
           p->platform_radius >= 0.0;
}

/* Sine and cosine in degrees, exact at multiples of 30 deg (1/2 and sqrt(3)/2
   correctly rounded), so that the nominal robot's chains at 120 and 240 deg are
   placed as exactly as the number format allows and its symmetry survives. */
static void sincosd_exact(double deg, double *s, double *c)
{
    double k = deg / 30.0;
    if (k == floor(k) && fabs(k) < 1e9) {
        long m = (long)fmod(k, 12.0);
        m = m < 0 ? m + 12 : m;
        const double h = 0.8660254037844386;  /* sqrt(3)/2, correctly rounded */
        const double sv[12] = {0.0, 0.5, h, 1.0, h, 0.5, 0.0, -0.5, -h, -1.0, -h, -0.5};
        *s = sv[m];
        *c = sv[(m + 3) % 12];
        return;
    }
    dk_sincosd(deg, s, c);
}

/* The chain frame is Rz(base_angle + axis_yaw) Rx(axis_tilt): its x column is the arm
   at theta = 0, its y column the joint axis, its z column the direction of rising. */
static void chain_from_params(dk_chain *c, const dk_chain_params *p)
{
    double sg, cg, sp, cp, st, ct, sj, cj;
    sincosd_exact(p->base_angle, &sg, &cg);
    sincosd_exact(p->base_angle + p->axis_yaw, &sp, &cp);
    sincosd_exact(p->axis_tilt, &st, &ct);
    sincosd_exact(p->platform_angle, &sj, &cj);

    c->base[0] = p->base_radius * cg;
    c->base[1] = p->base_radius * sg;
    c->base[2] = p->base_height;
    c->e1[0] = cp;
    c->e1[1] = sp;
    c->e1[2] = 0.0;
    c->axis[0] = -sp * ct;
    c->axis[1] = cp * ct;
    c->axis[2] = st;
    c->e2[0] = sp * st;
    c->e2[1] = -cp * st;
    c->e2[2] = ct;
    c->joint[0] = p->platform_radius * cj;
    c->joint[1] = p->platform_radius * sj;
    c->joint[2] = p->platform_height;
    c->l1 = p->l1;
    c->l2 = p->l2;
    c->offset = p->theta_offset;
    c->l1l1_l2l2 = (p->l1 - p->l2) * (p->l1 + p->l2);
}

/* The chain in LinuxCNC's rotarydeltakins frame (see dk_kins.h): every vector turned
   by -90 deg about z, (x, y) -> (y, -x), exact; e2 and the offset negated, so that
   theta is the seed's negated. */
static void chain_to_rotarydelta(dk_chain *c)
{
    double *v[5] = {c->base, c->e1, c->e2, c->axis, c->joint};
    for (int k = 0; k < 5; k++) {
        double x = v[k][0];
        v[k][0] = v[k][1];
        v[k][1] = -x;
    }
    for (int j = 0; j < 3; j++)
        c->e2[j] = -c->e2[j];
    c->offset = -c->offset;
}

int dk_model_init(dk_model *m, const dk_chain_params *params, double lE)
{
    return dk_model_init_frame(m, params, lE, DK_FRAME_SEED);
}

int dk_model_init_frame(dk_model *m, const dk_chain_params *params, double lE, int frame)
{
    if (!m || !params || (frame != DK_FRAME_SEED && frame != DK_FRAME_ROTARYDELTA))
        return DK_BAD_ARGUMENT;
    memset(m, 0, sizeof *m);
    if (!(fabs(lE) <= DK_MAX_LENGTH))
        return DK_BAD_GEOMETRY;
    for (int i = 0; i < 3; i++)
        if (!params_valid(&params[i]))
            return DK_BAD_GEOMETRY;
    for (int i = 0; i < 3; i++) {
        m->params[i] = params[i];
        chain_from_params(&m->chain[i], &params[i]);
        if (frame == DK_FRAME_ROTARYDELTA)
            chain_to_rotarydelta(&m->chain[i]);
    }
    m->lE = lE;
    m->frame = frame;
    return DK_OK;
}

int dk_model_nominal(dk_model *m, double R, double r, double l1, double l2, double lE)
{
    return dk_model_nominal_frame(m, R, r, l1, l2, lE, DK_FRAME_SEED);
}

int dk_model_nominal_frame(dk_model *m, double R, double r, double l1, double l2, double lE,
                           int frame)
{
    dk_chain_params p[3];
    if (!m)
        return DK_BAD_ARGUMENT;
    for (int i = 0; i < 3; i++)
        dk_chain_nominal(&p[i], i, R, r, l1, l2);
    return dk_model_init_frame(m, p, lE, frame);
}

const char *dk_status_message(int32_t status)
{
    switch (status & DK_CODE_MASK) {
    case DK_OK: return "ok";
    case DK_UNREACHABLE: return "outside the workspace: a chain cannot reach the point";
    case DK_NONFINITE: return "input is NaN or infinite";
    case DK_SINGULAR: return "singular pose";
    case DK_BAD_ARGUMENT: return "bad argument";
    case DK_BAD_GEOMETRY: return "bad geometry: parameters not finite or lengths not positive";
    case DK_OUT_OF_RANGE: return "input out of range (|coordinate| > 1e75 mm or |angle| > 1e15 deg)";
    default: return "unknown status";
    }
}
