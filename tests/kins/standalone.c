/* A plain C program using the kinematics core: no Python anywhere.  Prints the
   inverse of (0, 0, -900) and the forward of (0, 0, 0) for Williams' geometry, and the
   status of an unreachable point.  Built and run by tests/kins/test_c_api.py. */
#include <math.h>
#include <stdio.h>

#include "kins/dk_kins.h"

int main(void)
{
    dk_model m;
    double R = sqrt(3.0) * 567.0 / 6.0, r = sqrt(3.0) * 76.0 / 3.0;
    if (dk_model_nominal(&m, R, r, 524.0, 1244.0, 0.0) != DK_OK)
        return 1;
    double theta[3], xyz[3];
    int st = dk_inverse1(&m, 0.0, 0.0, -900.0, theta, DK_ELBOW_OUT);
    printf("inverse %d %.12f %.12f %.12f\n", st, theta[0], theta[1], theta[2]);
    st = dk_forward1(&m, 0.0, 0.0, 0.0, xyz, DK_PLATFORM_BELOW);
    printf("forward %d %.12f %.12f %.12f\n", st, xyz[0], xyz[1], xyz[2]);
    st = dk_inverse1(&m, 0.0, 0.0, -3000.0, theta, DK_ELBOW_OUT);
    printf("unreachable %d %s %d\n", st & DK_CODE_MASK, dk_status_message(st),
           isnan(theta[0]));
    return 0;
}
