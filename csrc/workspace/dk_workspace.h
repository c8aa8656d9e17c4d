/*
 * dk_workspace.h - workspace analysis kernels: everything the workspace report needs
 * about a tool point, in one pass, for tens of millions of points.
 *
 * At each point (tool point, mm), with the inverse kinematics of the chosen elbow
 * branch (dk_inverse itself, so reachability is the kinematics' own):
 *   flags        DK_WS_REACHABLE   the inverse kinematics has a solution
 *                DK_WS_JOINTS      joint_min <= theta_i <= joint_max (commanded, deg)
 *                DK_WS_PASSIVE     |swing_i| <= swing_max and elbow_min <= elbow_i <=
 *                                  elbow_max, i = 0..2 (deg; as dk_passive)
 *                DK_WS_CONDITIONED 1/cond(J) >= min_conditioning
 *                (DK_WS_USABLE: all four; the "workspace" is REACHABLE and JOINTS)
 *   conditioning 1/cond(J) in [0, 1], cond the 2-norm condition number of J
 *                (xdot [mm/s] = J thetadot [rad/s]); every entry of J is in mm/rad,
 *                so cond(J) is dimensionless and needs no characteristic length
 *   det_x        det J_x with unit rows, in [-1, 1] (as dk_singularity)
 *   det_theta    det J_theta normalised: prod_i f_i^ . a'_i, in [-1, 1] (likewise)
 *   speed        mm/s: the largest tool speed available in every direction with
 *                |thetadot_i| <= max_velocity_i: the radius of the sphere inscribed
 *                in the velocity polytope {J thetadot}, min_i vmax_i l1_i |f_i^.a'_i|
 *   force        N: the largest tool force available in every direction with
 *                |tau_i| <= max_torque_i (N m): the inscribed radius of the force
 *                polytope {F : |(J^T F)_i| <= tau_i}, min_i tau_i / |J e_i|
 * Where the inverse kinematics fails (or the input is not finite) the flags are 0
 * and the values NaN.
 *
 * The condition number is in closed form, from the invariants of the 3x3 Gram matrix
 * W W^T (W = J^-1 scaled, rows f_i^ prod_{j!=i} f_j^.a'_j: no division, so an inverse
 * singular pose gives 0): its largest eigenvalue by the trigonometric solution of the
 * characteristic cubic, the other two from the sum of the squared 2x2 minors and the
 * determinant.  Where two singular values nearly coincide (within 1 %: around the z
 * axis of the nominal robot, at isotropic poses), where those roots lose half their
 * digits, the point is redone by one-sided Jacobi, as dk_singularity does everywhere.
 * Against dk_singularity: relative differences below 1e-11 (measured over random
 * points).  Cost, one core, IK-solvable points: all of the above ~60 ns a point,
 * where dk_singularity alone takes ~410 and dk_passive ~160.
 *
 * Pure C99, no globals, no allocation; the limits are checked (NaN, min > max,
 * min_conditioning outside [0, 1], negative velocities or torques: DK_BAD_ARGUMENT).
 */
#ifndef DK_WORKSPACE_H
#define DK_WORKSPACE_H

#include "kins/dk_kins.h"

#ifdef __cplusplus
extern "C" {
#endif

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

#define DK_WS_REACHABLE 1
#define DK_WS_JOINTS 2
#define DK_WS_PASSIVE 4
#define DK_WS_CONDITIONED 8
#define DK_WS_USABLE 15
#define DK_WS_WORKSPACE 3   /* REACHABLE | JOINTS: the reachable workspace */

/* What bounds the workspace (infinite limits are allowed: no limit). */
typedef struct dk_ws_limits {
    double joint_min[3], joint_max[3];  /* deg, commanded angles ([JOINT_n]MIN/MAX_LIMIT) */
    double swing_max;                   /* deg ([KINS]SWING_LIMIT) */
    double elbow_min, elbow_max;        /* deg ([KINS]ELBOW_MIN, ELBOW_MAX) */
    double min_conditioning;            /* 1/cond(J) ([KINS]MIN_CONDITIONING), 0..1 */
    double max_velocity[3];             /* deg/s ([JOINT_n]MAX_VELOCITY), >= 0 */
    double max_torque[3];               /* N m, >= 0 (1: force per unit torque) */
    int32_t branch;                     /* DK_ELBOW_OUT or DK_ELBOW_IN */
} dk_ws_limits;

/* Per-point outputs; any pointer may be NULL. */
typedef struct dk_ws_values {
    uint8_t *flags;
    double *conditioning, *det_x, *det_theta, *speed, *force;
} dk_ws_values;

/* The same as float maps, for grids. */
typedef struct dk_ws_maps {
    uint8_t *flags;
    float *conditioning, *det_x, *det_theta, *speed, *force;
} dk_ws_maps;

/* Columns of the per-slice statistics of dk_ws_grid (one row per z index).
   "workspace" points: REACHABLE and JOINTS; "usable": all four flags. */
#define DK_WS_STAT_WORKSPACE 0      /* count of workspace points */
#define DK_WS_STAT_USABLE 1         /* count of usable points */
#define DK_WS_STAT_REACHABLE 2      /* count of points the inverse kinematics solves */
#define DK_WS_STAT_SUM_COND_WS 3    /* sum of 1/cond over the workspace points */
#define DK_WS_STAT_SUM_COND_US 4    /* sum of 1/cond over the usable points */
#define DK_WS_STAT_MIN_COND_WS 5    /* min of 1/cond over the workspace points */
#define DK_WS_STAT_MIN_SPEED_WS 6   /* min speed over the workspace points, mm/s */
#define DK_WS_STAT_MIN_SPEED_US 7   /* ... over the usable points */
#define DK_WS_STAT_MIN_FORCE_WS 8   /* min force over the workspace points, N */
#define DK_WS_STAT_MIN_FORCE_US 9
#define DK_WS_STAT_MIN_R2_NOT_US 10 /* min x^2 + y^2 of the points not usable, mm^2 */
#define DK_WS_STAT_MIN_R2_NOT_WS 11 /* min x^2 + y^2 of the points not in the workspace */
#define DK_WS_STAT_MIN_DET_X_WS 12  /* min and max of det_x over the workspace points */
#define DK_WS_STAT_MAX_DET_X_WS 13
#define DK_WS_STAT_MIN_DET_T_WS 14  /* min and max of det_theta over the workspace */
#define DK_WS_STAT_MAX_DET_T_WS 15
#define DK_WS_STAT_MAX_SPEED_US 16  /* max speed over the usable points */
#define DK_WS_STAT_MAX_COND_US 17   /* max of 1/cond over the usable points */
#define DK_WS_NSTATS 18

/* At n tool points (n x 3, mm).  Returns the number of points that are not usable,
   or -DK_BAD_ARGUMENT (NULL model, limits or points, n < 0, bad limits). */
ptrdiff_t dk_ws_points(const dk_model *m, const dk_ws_limits *lim, ptrdiff_t n,
                       const double *xyz, const dk_ws_values *out);

/* On the rectilinear grid (x[i], y[j], z[k]), i < nx, j < ny, k < nz, the slices
   k0 <= k < k1: point (i, j, k) goes to index (k ny + j) nx + i of every map (maps
   may be NULL, as may its pointers), and row k of stats (nz x DK_WS_NSTATS, may be
   NULL) gets the slice's statistics (counts as doubles; min over no point = +inf,
   max = -inf).  all_values 0: the values (and the flags PASSIVE and CONDITIONED)
   are only worked out at the workspace points, which is all the statistics need and
   half the time: elsewhere the flags are DK_WS_REACHABLE alone (or 0) and the
   values NaN; 1: at every point the inverse kinematics solves.  Disjoint slice
   ranges may run at once.  Returns the number of usable points in the range, or
   -DK_BAD_ARGUMENT. */
ptrdiff_t dk_ws_grid(const dk_model *m, const dk_ws_limits *lim, ptrdiff_t nx,
                     const double *x, ptrdiff_t ny, const double *y, ptrdiff_t nz,
                     const double *z, ptrdiff_t k0, ptrdiff_t k1, int32_t all_values,
                     const dk_ws_maps *maps, double *stats);

/* Where n rays leave a set: ray k is origin_k + rho dir_k (n x 3 each; dir need not
   be unit, rho is in its units), the set is the points whose flags include all of
   `require`.  From rho = r_lo[k] in steps of `step` up to r_hi[k] the first point out
   of the set is found, then the crossing is bisected to within tol:
   exit_rho[k] = the last rho found inside (the crossing is within tol beyond it),
   +inf if no sample up to r_hi[k] is out, NaN if the start r_lo[k] is already out
   (or the ray's numbers are not finite).  step > 0, tol > 0.  Returns the number of rays whose start is out,
   or -DK_BAD_ARGUMENT. */
ptrdiff_t dk_ws_ray_exit(const dk_model *m, const dk_ws_limits *lim, ptrdiff_t n,
                         const double *origin, const double *dir, const double *r_lo,
                         const double *r_hi, double step, double tol, int32_t require,
                         double *exit_rho);

/* cdef-end */

#ifdef __cplusplus
}
#endif

#endif /* DK_WORKSPACE_H */
