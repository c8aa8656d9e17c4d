/*
 * dk_kins.h - the kinematics: the minimal-parameter model, inverse, forward,
 * Jacobians, singularities, passive joints.
 *
 * Closed-form kinematics of a rotary DELTA robot in the minimal-parameter model of
 * Milutinovic et al. (Belgrade DELTA robot), for the nominal robot and for the exact
 * robot with per-chain geometric errors.  Pure C99: no globals, no allocation, no
 * Python; every function checks its arguments and reports per point.
 *
 * Conventions (base frame {B}: origin at the centre of the actuated joints, z up,
 * the platform below the base, chain i = 0, 1, 2 at gamma_i = 0, 120, 240 deg):
 *   b_i   actuated joint position, p_i platform joint position in {P} (parallel to {B})
 *   a_i   upper-arm direction = cos(theta_i) e1_i + sin(theta_i) e2_i; nominally
 *         e1_i = [cos g, sin g, 0] (outward), e2_i = [0, 0, 1]: theta > 0 raises the elbow
 *   chain constraint (seed eq. 14): |p + p_i - b_i - l1 a_i|^2 = l2^2
 *   tool point x_E = x_P, y_E = y_P, z_E = z_P - lE (seed eqs. 3-4)
 * Units: mm and degrees at this interface; Jacobians in mm per radian.
 *
 * Arrays are row-major, one point per row: xyz[3*k + c], theta[3*k + c].  Batch
 * functions return the number of points whose status is not DK_OK, or a negative
 * DK_BAD_ARGUMENT when the call itself is malformed (NULL model or array, n < 0,
 * unknown branch).  Where a status is not DK_OK the point's outputs are NaN.
 * Input and output arrays may be the same array; otherwise they must not overlap.
 */
#ifndef DK_KINS_H
#define DK_KINS_H

#include <stddef.h>
#include <stdint.h>
#include "dk_status.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* Branch selectors. */
#define DK_ELBOW_OUT 0       /* inverse: the seed's first solution (larger theta) */
#define DK_ELBOW_IN 1
#define DK_PLATFORM_BELOW 0  /* forward: platform below the plane of the elbows */
#define DK_PLATFORM_ABOVE 1

/* Pose classes (dk_singularity's kind): bit 0 inverse, bit 1 direct singular. */
#define DK_REGULAR 0
#define DK_INVERSE_SINGULAR 1
#define DK_DIRECT_SINGULAR 2
#define DK_COMBINED_SINGULAR 3

/* One chain as the user describes it: the exact model's parameters.  The nominal
   robot has base (R, 120 i deg, 0), no axis errors, no offset, platform
   (r, 120 i deg, 0). */
typedef struct dk_chain_params {
    double base_radius;     /* mm: distance of the actuated joint from the z axis */
    double base_angle;      /* deg: its azimuth gamma_i */
    double base_height;     /* mm: its z */
    double axis_yaw;        /* deg: joint axis turned about z, away from the tangent */
    double axis_tilt;       /* deg: joint axis turned about the chain's radial line */
    double theta_offset;    /* deg: joint zero error, true angle = commanded + offset */
    double l1;              /* mm: upper arm, actuated joint to elbow */
    double l2;              /* mm: forearm (parallelogram), elbow to platform joint */
    double platform_radius; /* mm: platform joint, distance from the platform centre */
    double platform_angle;  /* deg: its azimuth in {P} */
    double platform_height; /* mm: its z in {P} */
} dk_chain_params;

/* One chain as the kernels use it (derived by dk_model_init). */
typedef struct dk_chain {
    double base[3];   /* b_i, mm */
    double e1[3];     /* unit: upper-arm direction at theta = 0 */
    double e2[3];     /* unit: e1 x axis, the direction the elbow rises */
    double axis[3];   /* unit: the actuated joint axis */
    double joint[3];  /* p_i in {P}, mm */
    double l1, l2;    /* mm */
    double offset;    /* deg */
    double l1l1_l2l2; /* l1^2 - l2^2, mm^2 */
} dk_chain;

/* The world frame and joint sign a model works in.  DK_FRAME_SEED: the seed's (chain
   0 on +x, theta > 0 raises the elbow).  DK_FRAME_ROTARYDELTA: LinuxCNC's
   rotarydeltakins' ((x, y) = (y_seed, -x_seed), theta = -theta_seed).  The chain
   parameters are always given in the seed's frame; a model in LinuxCNC's has its
   chain vectors turned by -90 deg about z (exactly: a swap and a negation), e2 and
   the offsets negated, and its elbow branches named as in the seed (the same
   assembly).  The passive angles are the same in both. */
#define DK_FRAME_SEED 0
#define DK_FRAME_ROTARYDELTA 1

typedef struct dk_model {
    dk_chain chain[3];
    dk_chain_params params[3];
    double lE;        /* mm: tool length below the platform */
    int frame;        /* DK_FRAME_SEED or DK_FRAME_ROTARYDELTA */
} dk_model;

/* The nominal chain i (0, 1, 2) of a robot with base radius R, platform radius r,
   upper arm l1, forearm l2.  Returns DK_OK or DK_BAD_ARGUMENT. */
int dk_chain_nominal(dk_chain_params *out, int i, double R, double r,
                     double l1, double l2);

/* Build a model from three chains and the tool length.  Returns DK_OK, or
   DK_BAD_GEOMETRY (the model is then left zeroed), or DK_BAD_ARGUMENT. */
int dk_model_init(dk_model *m, const dk_chain_params *params, double lE);

/* dk_model_init in a world frame (DK_FRAME_*; another value is DK_BAD_ARGUMENT). */
int dk_model_init_frame(dk_model *m, const dk_chain_params *params, double lE, int frame);

/* The nominal robot: dk_chain_nominal for each chain, then dk_model_init. */
int dk_model_nominal(dk_model *m, double R, double r, double l1, double l2, double lE);
int dk_model_nominal_frame(dk_model *m, double R, double r, double l1, double l2, double lE,
                           int frame);

/* Inverse kinematics: tool points (n x 3, mm) to joint angles (n x 3, deg, wrapped to
   (-180, 180]).  branch: DK_ELBOW_OUT or DK_ELBOW_IN.  status may be NULL. */
ptrdiff_t dk_inverse(const dk_model *m, ptrdiff_t n, const double *xyz, double *theta,
                     int32_t *status, int branch);

/* Forward kinematics: joint angles (n x 3, deg) to tool points (n x 3, mm).
   branch: DK_PLATFORM_BELOW or DK_PLATFORM_ABOVE: of the two intersections of the
   three spheres (mirror images in the plane of their centres, the elbows moved in by
   the platform joint offsets), the lower or the upper.  status may be NULL;
   DK_UNREACHABLE there means the angles cannot be assembled, DK_SINGULAR that the
   sphere centres are collinear. */
ptrdiff_t dk_forward(const dk_model *m, ptrdiff_t n, const double *theta, double *xyz,
                     int32_t *status, int branch);

/* One point each way, for callers with one pose at a time (a servo period).
   Return the point's status. */
int dk_inverse1(const dk_model *m, double x, double y, double z, double *theta3,
                int branch);
int dk_forward1(const dk_model *m, double t0, double t1, double t2, double *xyz3,
                int branch);

/* Jacobians at tool points (IK with the given elbow branch first).  With f_i the
   forearm vector (elbow to platform joint, mm) and a'_i = d a_i / d theta_i:
     Jx (n x 3 x 3): row i = f_i^T                          [mm]
     Jtheta (n x 3): diagonal, l1_i f_i . a'_i             [mm^2 / rad]
     J (n x 3 x 3) = Jx^-1 diag(Jtheta): xdot = J thetadot [mm / rad]
   so that Jx xdot = diag(Jtheta) thetadot.  Any output may be NULL.  Where Jx is
   singular (its determinant with unit rows below 1e-12, where J's entries would be
   rounding noise) J is NaN and the status DK_SINGULAR; Jx and Jtheta are still given. */
ptrdiff_t dk_jacobian(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                      double *J, double *Jx, double *Jtheta, int32_t *status);

/* Singularity analysis at tool points:
     det_x:     det of Jx with unit rows, in [-1, 1] (0: direct singular, the forearms
                parallel to one plane)
     det_theta: product of f_i^ . a'_i, in [-1, 1] (0: inverse singular, a forearm in
                line with its upper arm in the arm plane: a workspace boundary)
     cond:      2-norm condition number of J (inf at a singular pose)
     kind:      DK_REGULAR, DK_INVERSE_SINGULAR, DK_DIRECT_SINGULAR or
                DK_COMBINED_SINGULAR: |det_x| < tol, min_i |f_i^ . a'_i| < tol
   Any output may be NULL. */
ptrdiff_t dk_singularity(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                         double tol, double *det_x, double *det_theta, double *cond,
                         int32_t *kind, int32_t *status);

/* Passive joint angles at tool points, per chain (n x 3, deg):
     swing: the forearm's angle out of the arm plane (the plane normal to the actuated
            axis), positive towards the axis direction; the parallelogram's shear
     elbow: in the arm plane, the angle at the elbow from the upper arm (elbow to
            actuated joint) to the forearm, positive in the elbow-out assembly;
            +-180 with the arm stretched straight
   Either output may be NULL. */
ptrdiff_t dk_passive(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                     double *swing, double *elbow, int32_t *status);

/* What the check needs at each point, every pose solved once: theta and status
   (n x 3, n: dk_inverse's), swing and elbow (n x 3: dk_passive's) and, where cond is
   not NULL, the condition number (n: dk_singularity's), the same figures to the bit.
   Returns dk_inverse's count of points not solved, or -DK_BAD_ARGUMENT. */
ptrdiff_t dk_pose_figures(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                          double *theta, int32_t *status, double *swing, double *elbow,
                          double *cond);

/* The vectorised math the kernels use, exported so that it can be tested:
   atan2 in radians, and sine and cosine of an angle in degrees. */
ptrdiff_t dk_atan2_batch(ptrdiff_t n, const double *y, const double *x, double *out);
ptrdiff_t dk_sincosd_batch(ptrdiff_t n, const double *deg, double *s, double *c);

/* A short English description of a status code. */
const char *dk_status_message(int32_t status);

/* cdef-end */

#endif /* DK_KINS_H */
