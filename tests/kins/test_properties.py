"""Properties over random geometries and poses (hypothesis): round trips, the chain
equations, agreement with the reference, and that any input gives an answer or a
status, never garbage."""
import math

import numpy as np
from support.robots import reference_of
from support.reference import elbow_side
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import deltakins as dk
from deltakins.kinematics import lib

SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])

lengths = st.floats(min_value=20.0, max_value=2000.0)


@st.composite
def robots(draw, exact=st.booleans()):  # noqa: B008 (hypothesis strategies)
    l1 = draw(lengths)
    l2 = draw(st.floats(min_value=1.2, max_value=4.0)) * l1
    R = draw(st.floats(min_value=0.05, max_value=1.0)) * l1
    r = draw(st.floats(min_value=0.02, max_value=1.0)) * R
    lE = draw(st.floats(min_value=-0.2, max_value=0.5)) * l1
    robot = dk.Delta(R, r, l1, l2, lE)
    if draw(exact):
        e = draw(st.floats(min_value=1e-4, max_value=1e-2)) * l1
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        chains = []
        for c in robot.chains:
            u = lambda s=e: float(rng.uniform(-s, s))  # noqa: E731
            a = lambda: float(rng.uniform(-0.5, 0.5))  # noqa: E731
            chains.append(dk.Chain(abs(c.base_radius + u()), c.base_angle + a(), c.l1 + u(),
                                   c.l2 + u(), abs(c.platform_radius + u()),
                                   c.platform_angle + a(),
                                   base_height=u(), axis_yaw=a(), axis_tilt=a(),
                                   theta_offset=a(), platform_height=u()))
        robot = robot.with_chains(chains)
    return robot


joints = st.lists(st.floats(min_value=-40.0, max_value=80.0), min_size=3, max_size=3)


@SETTINGS
@given(robots(), joints)
def test_forward_then_inverse_is_the_identity(robot, theta):
    xyz, status = robot.forward_status([theta])
    assume(status[0] == 0)
    s = robot.singularity(xyz[0])
    assume(s.cond < 1e3 and s.kind == dk.PoseKind.REGULAR)
    side = elbow_side(reference_of(robot), xyz, np.array([theta]))[0]
    assume(np.abs(side).min() > 1e-3)  # clear of the two roots' meeting point
    tol = 1e-9 * max(1.0, s.cond / 10)
    elbow = "out" if (side > 0).all() else "in" if (side < 0).all() else None
    if elbow is not None:  # every chain on the same side: one branch gives theta back
        back = robot.inverse(xyz[0], elbow=elbow)
        assert np.abs(back - theta).max() <= tol / np.abs(side).min()
    # whichever assembly, the inverse solution reproduces the point through one of the
    # two forward assemblies
    back = robot.inverse(xyz[0])
    errors = [np.abs(robot.forward_status([back], platform=p)[0][0] - xyz[0]).max()
              for p in ("below", "above")]
    assert np.nanmin(errors) <= tol * max(robot.l1, 1.0)


@SETTINGS
@given(robots(), joints)
def test_inverse_solves_the_reference_chain_equations(robot, theta):
    xyz, status = robot.forward_status([theta])
    assume(status[0] == 0)
    ref = reference_of(robot)
    for elbow in ("out", "in"):
        t, st_ = robot.inverse_status(xyz, elbow=elbow)
        assert st_[0] == 0  # a point the robot reaches has both roots
        res = ref.residual(xyz + [0, 0, robot.lE], t)
        assert np.abs(res).max() <= 1e-8 * robot.l2**2


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)


@SETTINGS
@given(robots(exact=st.just(True)), st.lists(finite, min_size=3, max_size=3))
def test_any_input_gives_an_answer_or_a_status(robot, values):
    for fn in (robot.inverse_status, robot.forward_status):
        out, status = fn([values])
        code = status[0] & lib.DK_CODE_MASK
        if code == 0:
            assert np.isfinite(out).all()
        else:
            assert np.isnan(out).all()
            if not all(math.isfinite(v) for v in values):
                assert code == lib.DK_NONFINITE
    J = robot.jacobian([values])
    assert np.isfinite(J).all() or np.isnan(J).all()
