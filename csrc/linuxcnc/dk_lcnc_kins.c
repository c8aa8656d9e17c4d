/*
 * dk_lcnc_kins.c - deltakins' kinematics as a LinuxCNC 2.9 kinematics module:
 * [KINS]KINEMATICS = deltakins, "loadrt deltakins".  Built (deltakins linuxcnc install)
 * from this file and exactly the kinematics sources the Python extension compiles,
 * with the same compiler flags, so that LinuxCNC's joints are deltakins' to the bit.
 *
 * The frame and joint sign are by default LinuxCNC's rotarydeltakins' (so a config
 * changes only the module's name): theta_lcnc = -theta, (x, y)_lcnc = (y, -x), z the
 * same.  "loadrt deltakins conventions=seed" keeps deltakins' own (the seed's) frame
 * and sign instead: the programs and joint angles of "deltakins run", as the configs
 * "deltakins linuxcnc config" writes use it.  Joints 3..8 are A B C U V W unchanged.
 * Pins (float in unless said):
 *   deltakins.platformradius, thighlength, shinlength, footradius: rotarydeltakins'
 *     (R, l1, l2, r), its defaults 10, 10, 14, 6;  deltakins.toollength: lE (0);
 *   deltakins.exact (bit in): the chains below instead of the four lengths;
 *   deltakins.chain.N.KEY, N 0..2: the exact model's [CHAIN_n] keys in deltakins'
 *     frame and units (base-radius, base-angle, ... platform-height), the nominal
 *     chains of the default lengths at load;
 *   deltakins.status (s32 out): the C status of the last call that failed (0 none);
 *   deltakins.fail-count (u32 out): the calls that failed.
 * The model is rebuilt only when a pin's value changes; kinematicsForward and
 * kinematicsInverse (every servo period) neither allocate nor block.
 */
#include "rtapi.h"
#include "rtapi_app.h"
#include "hal.h"
#include "kinematics.h"

#include "kins/dk_kins.h"

MODULE_AUTHOR("deltakins");
MODULE_DESCRIPTION("rotary delta kinematics: deltakins' nominal and exact models");
MODULE_LICENSE("GPL");

#define N_LENGTHS 5
#define N_KEYS 11
#define N_VALUES (N_LENGTHS + 3 * N_KEYS + 1)

static const char *const length_names[N_LENGTHS] = {
    "platformradius", "thighlength", "shinlength", "footradius", "toollength"};
static const double length_defaults[N_LENGTHS] = {10.0, 10.0, 14.0, 6.0, 0.0};
static const char *const key_names[N_KEYS] = {
    "base-radius", "base-angle", "base-height", "axis-yaw", "axis-tilt", "theta-offset",
    "l1", "l2", "platform-radius", "platform-angle", "platform-height"};

typedef struct {
    hal_float_t *length[N_LENGTHS];  /* R, l1, l2, r, lE */
    hal_bit_t *exact;
    hal_float_t *chain[3][N_KEYS];
    hal_s32_t *status;
    hal_u32_t *fail_count;
    double built[N_VALUES];          /* the pins' values the model was built from */
    int built_status;                /* dk_model_*'s status for them */
    int have_model;
    dk_model model;
} dk_lcnc;

/* LinuxCNC calls the kinematics functions without a context: the one instance (in HAL
   shared memory) is reached through this pointer, set once at load. */
static dk_lcnc *kins;
static int comp_id;
/* DK_FRAME_ROTARYDELTA or DK_FRAME_SEED (conventions=, read once at load): the model
   itself is built in it, so that deltakins' Delta in the same frame is this to the bit */
static int frame = DK_FRAME_ROTARYDELTA;

static char *conventions = "rotarydelta";
RTAPI_MP_STRING(conventions, "frame and joint sign: rotarydelta (LinuxCNC's) or seed (deltakins')");

static void chain_values(const dk_chain_params *c, double *v)
{
    const double values[N_KEYS] = {c->base_radius, c->base_angle, c->base_height, c->axis_yaw,
                                   c->axis_tilt, c->theta_offset, c->l1, c->l2,
                                   c->platform_radius, c->platform_angle,
                                   c->platform_height};
    for (int k = 0; k < N_KEYS; k++)
        v[k] = values[k];
}

static void chain_params(const double *v, dk_chain_params *c)
{
    c->base_radius = v[0];
    c->base_angle = v[1];
    c->base_height = v[2];
    c->axis_yaw = v[3];
    c->axis_tilt = v[4];
    c->theta_offset = v[5];
    c->l1 = v[6];
    c->l2 = v[7];
    c->platform_radius = v[8];
    c->platform_angle = v[9];
    c->platform_height = v[10];
}

static void read_pins(const dk_lcnc *k, double *v)
{
    for (int i = 0; i < N_LENGTHS; i++)
        v[i] = *k->length[i];
    for (int n = 0; n < 3; n++)
        for (int key = 0; key < N_KEYS; key++)
            v[N_LENGTHS + N_KEYS * n + key] = *k->chain[n][key];
    v[N_VALUES - 1] = *k->exact ? 1.0 : 0.0;
}

/* The model for the pins as they are now: rebuilt only when one changed (NaN never
   equals itself: a NaN pin is rebuilt each call, and fails each call). */
static int current_model(dk_lcnc *k)
{
    double v[N_VALUES];
    read_pins(k, v);
    int same = k->have_model;
    for (int i = 0; same && i < N_VALUES; i++)
        same = v[i] == k->built[i];
    if (same)
        return k->built_status;
    if (v[N_VALUES - 1] != 0.0) {
        dk_chain_params params[3];
        for (int n = 0; n < 3; n++)
            chain_params(v + N_LENGTHS + N_KEYS * n, &params[n]);
        k->built_status = dk_model_init_frame(&k->model, params, v[4], frame);
    } else {
        k->built_status = dk_model_nominal_frame(&k->model, v[0], v[3], v[1], v[2], v[4],
                                                 frame);
    }
    for (int i = 0; i < N_VALUES; i++)
        k->built[i] = v[i];
    k->have_model = 1;
    return k->built_status;
}

static int failed(int status)
{
    *kins->status = status;
    *kins->fail_count += 1;
    return -1;
}

int kinematicsForward(const double *joint, struct EmcPose *world,
                      const KINEMATICS_FORWARD_FLAGS *fflags,
                      KINEMATICS_INVERSE_FLAGS *iflags)
{
    (void)fflags;
    (void)iflags;
    int status = current_model(kins);
    if (status != DK_OK)
        return failed(status);
    double xyz[3];
    status = dk_forward1(&kins->model, joint[0], joint[1], joint[2], xyz, DK_PLATFORM_BELOW);
    if (status != DK_OK)
        return failed(status);
    world->tran.x = xyz[0];
    world->tran.y = xyz[1];
    world->tran.z = xyz[2];
    world->a = joint[3];
    world->b = joint[4];
    world->c = joint[5];
    world->u = joint[6];
    world->v = joint[7];
    world->w = joint[8];
    return 0;
}

int kinematicsInverse(const struct EmcPose *world, double *joint,
                      const KINEMATICS_INVERSE_FLAGS *iflags,
                      KINEMATICS_FORWARD_FLAGS *fflags)
{
    (void)iflags;
    (void)fflags;
    int status = current_model(kins);
    if (status != DK_OK)
        return failed(status);
    double theta[3];
    status = dk_inverse1(&kins->model, world->tran.x, world->tran.y, world->tran.z, theta,
                         DK_ELBOW_OUT);
    if (status != DK_OK)
        return failed(status);
    joint[0] = theta[0];
    joint[1] = theta[1];
    joint[2] = theta[2];
    joint[3] = world->a;
    joint[4] = world->b;
    joint[5] = world->c;
    joint[6] = world->u;
    joint[7] = world->v;
    joint[8] = world->w;
    return 0;
}

KINEMATICS_TYPE kinematicsType(void)
{
    return KINEMATICS_BOTH;
}

KINS_NOT_SWITCHABLE
EXPORT_SYMBOL(kinematicsType);
EXPORT_SYMBOL(kinematicsForward);
EXPORT_SYMBOL(kinematicsInverse);

static int make_pins(dk_lcnc *k)
{
    int r = 0;
    for (int i = 0; r == 0 && i < N_LENGTHS; i++)
        r = hal_pin_float_newf(HAL_IN, &k->length[i], comp_id, "deltakins.%s", length_names[i]);
    if (r == 0)
        r = hal_pin_bit_newf(HAL_IN, &k->exact, comp_id, "deltakins.exact");
    for (int n = 0; n < 3; n++)
        for (int key = 0; r == 0 && key < N_KEYS; key++)
            r = hal_pin_float_newf(HAL_IN, &k->chain[n][key], comp_id, "deltakins.chain.%d.%s",
                                   n, key_names[key]);
    if (r == 0)
        r = hal_pin_s32_newf(HAL_OUT, &k->status, comp_id, "deltakins.status");
    if (r == 0)
        r = hal_pin_u32_newf(HAL_OUT, &k->fail_count, comp_id, "deltakins.fail-count");
    return r;
}

static void set_defaults(dk_lcnc *k)
{
    for (int i = 0; i < N_LENGTHS; i++)
        *k->length[i] = length_defaults[i];
    *k->exact = 0;
    for (int n = 0; n < 3; n++) {
        dk_chain_params c;
        double v[N_KEYS];
        dk_chain_nominal(&c, n, length_defaults[0], length_defaults[3], length_defaults[1],
                         length_defaults[2]);
        chain_values(&c, v);
        for (int key = 0; key < N_KEYS; key++)
            *k->chain[n][key] = v[key];
    }
    *k->status = 0;
    *k->fail_count = 0;
    k->have_model = 0;
}

static int equal(const char *a, const char *b)
{
    while (*a != '\0' && *a == *b) {
        a++;
        b++;
    }
    return *a == *b;
}

int rtapi_app_main(void)
{
    if (conventions == NULL || !(equal(conventions, "rotarydelta") || equal(conventions, "seed"))) {
        rtapi_print_msg(RTAPI_MSG_ERR, "deltakins: conventions=%s: it is rotarydelta "
                        "(LinuxCNC's frame and joint sign, the default) or seed (deltakins')\n",
                        conventions == NULL ? "(none)" : conventions);
        return -EINVAL;
    }
    frame = equal(conventions, "seed") ? DK_FRAME_SEED : DK_FRAME_ROTARYDELTA;
    comp_id = hal_init("deltakins");
    if (comp_id < 0)
        return comp_id;
    kins = hal_malloc(sizeof(dk_lcnc));
    if (kins == NULL || make_pins(kins) != 0) {
        rtapi_print_msg(RTAPI_MSG_ERR, "deltakins: cannot make its pins\n");
        hal_exit(comp_id);
        return -1;
    }
    set_defaults(kins);
    hal_ready(comp_id);
    return 0;
}

void rtapi_app_exit(void)
{
    hal_exit(comp_id);
}
