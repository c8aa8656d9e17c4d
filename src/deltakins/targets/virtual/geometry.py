"""The virtual robot's drawing geometry: every part of the robot as 3D points, segments
and polylines, over T samples at once (no loop over time).

Millimetres, the base frame {B} of :mod:`deltakins.kinematics` (origin at the centre of
the actuated joints, z up, the platform below).  Shapes lead with the sample axis T;
after it, where a part belongs to a chain, the chain axis (3); a segment is its two end
points ``[..., 2, 3]`` (start, end), a polyline its points ``[..., K, 3]`` (closed ones
repeat the first point at the end).  That is what a viewer's line strips take: rerun's
``LineStrips3D`` takes ``geom.upper_arms[k]`` (three strips of two points) as it is.

The parts (see :class:`RobotGeometry` for the fields):

* the base, static: the circle and the triangle through the three actuated joints b_i,
  and each motor as a segment along its joint axis, centred on b_i;
* per chain: the upper arm b_i -> elbow; the parallelogram (forearm) as its two rods,
  from elbow +- w/2 along the joint axis to platform joint +- w/2 along the same axis
  (the rods stay parallel and of length l2: that is what a parallelogram does), and its
  two cross links, at the elbow and at the platform;
* the platform: its plate's outline, the hexagon through the rods' ends (its edges
  along the cross links pass through the three platform joints), the triangle through
  the joints, and its centre;
* the tool: the platform centre down lE to the tool point, a marker segment from the
  tool point along the 4th axis' direction (the x axis turned by the angle a about z),
  and the tool point.

The joint axis of each chain (the direction of both cross links) is the actuated joint's
axis: in a rotary delta the elbow's axis and the platform's are parallel to it (the
parallelogram keeps the platform parallel to the base).  For the exact model it is the
chain's own axis, with its yaw and tilt errors, and every position comes from
:meth:`Delta.links` (the per-chain base, arm length, zero offset and platform joint).

The parallelogram width w is ``[KINS]PARALLELOGRAM_WIDTH`` (mm; 100 when absent; see
:func:`parallelogram_width`).  It only draws: the kinematics, the passive angles and
the collision check model the forearm as the line through the rods' middle.
"""
from __future__ import annotations

import math
import os
from dataclasses import fields
from typing import Dict, List, Optional, Union

import numpy as np

from ...check import Obstacle, obstacles_from_ini
from ...config import ConfigError, Ini
from ...kinematics import Delta
from ...records import record

__all__ = [
    "RobotGeometry", "robot_geometry", "parallelogram_width", "joint_axes",
    "BoxShape", "CylinderShape", "obstacle_shapes", "DEFAULT_PARALLELOGRAM_WIDTH",
]

#: The parallelogram width (mm) when the INI has no [KINS]PARALLELOGRAM_WIDTH.
DEFAULT_PARALLELOGRAM_WIDTH = 100.0

_IniLike = Union[str, "os.PathLike[str]", Ini]


def _ini(ini: _IniLike) -> Ini:
    return ini if isinstance(ini, Ini) else Ini.read(ini)


def parallelogram_width(ini: _IniLike) -> float:
    """``[KINS]PARALLELOGRAM_WIDTH`` (mm): the distance between the two rods of each
    forearm parallelogram, along the joint axis; :data:`DEFAULT_PARALLELOGRAM_WIDTH`
    when absent.  Raises :class:`~deltakins.config.ConfigError` unless it is a positive
    number."""
    ini = _ini(ini)
    width = ini.number("KINS", "PARALLELOGRAM_WIDTH", DEFAULT_PARALLELOGRAM_WIDTH)
    if width <= 0.0:
        raise ConfigError(ini.path, ini.line_of("KINS", "PARALLELOGRAM_WIDTH"),
                          f"[KINS]PARALLELOGRAM_WIDTH = {width:g} must be positive (mm)")
    return width


def joint_axes(robot: Delta) -> np.ndarray:
    """(3, 3): row i is chain i's actuated joint axis (unit), as :meth:`Delta.links`
    turns the upper arm about it: the arm at theta = 0 crossed with the arm at 90 deg
    points against the axis (theta > 0 raises the elbow; nominally the axis is the
    tangent [-sin g, cos g, 0] of the base circle)."""
    links = robot.links(np.zeros((2, 3)), np.array([[0.0, 0.0, 0.0], [90.0, 90.0, 90.0]]))
    at0 = links.elbow[0] - links.base
    at90 = links.elbow[1] - links.base
    axes = np.cross(at90, at0)
    return axes / np.linalg.norm(axes, axis=-1, keepdims=True)


@record
class RobotGeometry:
    """The robot's parts over T samples (mm, base frame {B}).

    The base fields are static: read-only broadcast views with the leading T, every
    sample the same (``geom.base_outline[0]`` is the shape to log once).  Samples whose
    joint angles cannot be assembled (the forearms do not meet) are NaN in everything
    but the base, the upper arms, the elbows and their cross links; :attr:`valid` says
    which they are."""

    theta: np.ndarray            # (T, 3) deg: the actuated joint angles drawn
    a: np.ndarray                # (T,) deg: the 4th axis (tool rotation about z)
    width: float                 # mm: the parallelogram width w
    base_outline: np.ndarray     # (T, K+1, 3): closed circle through the actuated joints
    base_triangle: np.ndarray    # (T, 4, 3): closed triangle b_0 b_1 b_2 b_0
    motors: np.ndarray           # (T, 3, 2, 3): per chain, a segment along the joint axis
    #                              centred on b_i
    upper_arms: np.ndarray       # (T, 3, 2, 3): per chain [b_i, elbow_i]
    elbows: np.ndarray           # (T, 3, 3): the elbows (centre of the elbow cross link)
    joints: np.ndarray           # (T, 3, 3): the platform joints (centre of the platform
    #                              cross link)
    rods: np.ndarray             # (T, 3, 2, 2, 3): per chain, rod (the -w/2 one, the +w/2
    #                              one), [elbow end, platform end]
    elbow_links: np.ndarray      # (T, 3, 2, 3): per chain [elbow - w/2 u, elbow + w/2 u]
    platform_links: np.ndarray   # (T, 3, 2, 3): per chain [joint - w/2 u, joint + w/2 u]
    platform_outline: np.ndarray  # (T, 7, 3): closed hexagon through the rods' platform
    #                              ends, chain 0 -w/2, +w/2, chain 1 -w/2, ... (the cross
    #                              links are its edges 0, 2, 4: through the joints)
    platform_triangle: np.ndarray  # (T, 4, 3): closed triangle through the platform joints
    platform_center: np.ndarray  # (T, 3): the platform centre (tool point + [0, 0, lE])
    tool: np.ndarray             # (T, 2, 3): [platform centre, tool point]
    tool_marker: np.ndarray      # (T, 2, 3): [tool point, tool point + m [cos a, sin a, 0]]
    tool_point: np.ndarray       # (T, 3): forward(theta), the tool point x_E
    axes: np.ndarray             # (3, 3): the chains' joint axes u_i (unit), static

    def __len__(self) -> int:
        return self.theta.shape[0]

    @property
    def valid(self) -> np.ndarray:
        """(T,) bool: the samples whose pose could be assembled."""
        return np.isfinite(self.tool_point).all(axis=-1)

    def segments(self) -> Dict[str, np.ndarray]:
        """The parts drawn as segments, each ``(T, N, 2, 3)``: motors, upper_arms, rods
        (N = 6: chain 0's two rods, chain 1's, chain 2's), elbow_links, platform_links,
        tool and tool_marker (N = 1)."""
        T = len(self)
        return {
            "motors": self.motors,
            "upper_arms": self.upper_arms,
            "rods": self.rods.reshape(T, 6, 2, 3),
            "elbow_links": self.elbow_links,
            "platform_links": self.platform_links,
            "tool": self.tool[:, None],
            "tool_marker": self.tool_marker[:, None],
        }

    def polylines(self) -> Dict[str, np.ndarray]:
        """The outlines, each ``(T, K, 3)`` (closed: the last point is the first):
        base_outline, base_triangle, platform_outline, platform_triangle."""
        return {"base_outline": self.base_outline, "base_triangle": self.base_triangle,
                "platform_outline": self.platform_outline,
                "platform_triangle": self.platform_triangle}

    def at(self, k: int) -> "RobotGeometry":
        """Sample k alone, as a geometry of T = 1."""
        T = len(self)
        if not -T <= k < T:
            raise IndexError(f"sample {k} of {T}")
        sl = slice(k % T, k % T + 1)
        values = {}
        for f in fields(self):
            v = getattr(self, f.name)
            values[f.name] = v[sl] if isinstance(v, np.ndarray) and f.name != "axes" else v
        return RobotGeometry(**values)


def _circle_through(p: np.ndarray, n: int) -> np.ndarray:
    """(n + 1, 3): the closed circle through the three points p (3, 3), starting at p[0]."""
    u, v = p[0] - p[2], p[1] - p[2]
    w = np.cross(u, v)
    ww = float(w @ w)
    if ww < 1e-18:  # collinear: no circle, draw the points' polyline instead
        return np.concatenate([p, p[:1]])
    centre = p[2] + np.cross((u @ u) * v - (v @ v) * u, w) / (2.0 * ww)
    e1 = p[0] - centre
    rho = np.linalg.norm(e1)
    e1 = e1 / rho
    e2 = np.cross(w / math.sqrt(ww), e1)
    t = np.linspace(0.0, 2.0 * math.pi, n + 1)[:, None]
    circle = centre + rho * (np.cos(t) * e1 + np.sin(t) * e2)
    circle[-1] = circle[0]
    return circle


def _closed(points: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 4, 3): the triangle's corners and the first again."""
    return np.concatenate([points, points[..., :1, :]], axis=-2)


def robot_geometry(robot: Delta, thetas, a=None, width: float = DEFAULT_PARALLELOGRAM_WIDTH, *,
                   motor_length: Optional[float] = None, marker_length: Optional[float] = None,
                   circle_points: int = 96) -> RobotGeometry:
    """The robot's parts at the joint angles ``thetas`` (T, 3) deg and 4th-axis angles
    ``a`` (T,) deg (a scalar is every sample's; None: 0, or the 4th column of a (T, 4)
    ``thetas``), with parallelogram width ``width`` mm.  One joint vector (3,) gives
    T = 1.  ``motor_length`` (mm, default l1/4) is the drawn motor segment,
    ``marker_length`` (mm, default the platform radius r) the tool's rotation marker.

    All batch kinematics: :meth:`Delta.forward` for the tool point, :meth:`Delta.links`
    for the joints (the exact model's per-chain parameters included)."""
    th = np.asarray(thetas, dtype=np.float64)
    if th.ndim == 1:
        th = th[None]
    if th.ndim != 2 or th.shape[1] not in (3, 4):
        raise ValueError(f"thetas must be (T, 3) joint angles in deg, got shape {np.shape(thetas)}")
    T = th.shape[0]
    if a is None:
        a = th[:, 3] if th.shape[1] == 4 else 0.0
    a = np.array(a, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(T, float(a))
    if a.shape != (T,):
        raise ValueError(f"a must be (T,) = ({T},) 4th-axis angles in deg, got shape {a.shape}")
    width = float(width)
    if not (math.isfinite(width) and width > 0.0):
        raise ValueError(f"width must be a positive length in mm, not {width!r}")
    th = np.ascontiguousarray(th[:, :3])
    motor_length = robot.l1 / 4.0 if motor_length is None else float(motor_length)
    marker_length = robot.r if marker_length is None else float(marker_length)

    tool_point = robot.forward(th) if T else np.zeros((0, 3))   # (T, 3), NaN rows unassembled
    links = robot.links(tool_point, th)                          # base (3,3), (T,3,3) each
    base, elbows, joints = links.base, links.elbow, links.joint
    axes = joint_axes(robot)                                     # (3, 3)
    sign = np.array([-1.0, 1.0])[:, None]                       # (2, 1): the -w/2, +w/2 ends
    across = 0.5 * width * sign * axes[:, None, :]               # (3, 2, 3): -+ w/2 u_i
    elbow_links = elbows[:, :, None, :] + across                 # (T, 3, 2, 3)
    platform_links = joints[:, :, None, :] + across
    rods = np.stack([elbow_links, platform_links], axis=3)       # (T, chain, rod, end, 3)
    # a pose the forearms cannot close: no rods at all (not rods with one end at NaN)
    rods[~np.isfinite(tool_point).all(axis=-1)] = np.nan
    motors = base[:, None, :] + 0.5 * motor_length * sign * axes[:, None, :]  # (3, 2, 3)

    def static(x):
        return np.broadcast_to(x, (T,) + x.shape)

    platform_center = tool_point + np.array([0.0, 0.0, robot.lE])
    ar = np.radians(a)
    direction = np.stack([np.cos(ar), np.sin(ar), np.zeros_like(ar)], axis=-1)
    return RobotGeometry(
        theta=th, a=a, width=width,
        base_outline=static(_circle_through(base, circle_points)),
        base_triangle=static(_closed(base)),
        motors=static(motors),
        upper_arms=np.stack([np.broadcast_to(base, elbows.shape), elbows], axis=2),
        elbows=elbows, joints=joints, rods=rods,
        elbow_links=elbow_links, platform_links=platform_links,
        platform_outline=np.concatenate([platform_links.reshape(T, 6, 3),
                                         platform_links[:, :1, 0]], axis=1),
        platform_triangle=_closed(joints),
        platform_center=platform_center,
        tool=np.stack([platform_center, tool_point], axis=1),
        tool_marker=np.stack([tool_point, tool_point + marker_length * direction], axis=1),
        tool_point=tool_point,
        axes=axes,
    )


# -- obstacles ----------------------------------------------------------------------


@record(frozen=True)
class BoxShape:
    """An axis-aligned box: ``center`` (3,) and ``half_size`` (3,), mm."""

    name: str
    center: np.ndarray
    half_size: np.ndarray

    @property
    def min(self) -> np.ndarray:
        return self.center - self.half_size

    @property
    def max(self) -> np.ndarray:
        return self.center + self.half_size


@record(frozen=True)
class CylinderShape:
    """A vertical cylinder: ``center`` (3,) the middle of its axis, ``radius``, and its
    z range ``z_min`` .. ``z_max``, mm."""

    name: str
    center: np.ndarray
    radius: float
    z_min: float
    z_max: float

    @property
    def length(self) -> float:
        return self.z_max - self.z_min


def obstacle_shapes(ini: "_IniLike | List[Obstacle]") -> List["BoxShape | CylinderShape"]:
    """The ``[OBSTACLE_n]`` sections of a config (a path or an :class:`Ini`, parsed by
    :func:`deltakins.check.obstacles_from_ini`; or its list of obstacles) as drawing
    primitives, in the config's order."""
    obstacles = ini if isinstance(ini, list) else obstacles_from_ini(_ini(ini))
    out: List["BoxShape | CylinderShape"] = []
    for ob in obstacles:
        if ob.kind == "box":
            lo, hi = np.asarray(ob.lo, float), np.asarray(ob.hi, float)
            out.append(BoxShape(ob.name, (lo + hi) / 2.0, (hi - lo) / 2.0))
        elif ob.kind == "cylinder":
            cx, cy, z0 = (float(v) for v in ob.lo)
            radius, _, z1 = (float(v) for v in ob.hi)
            out.append(CylinderShape(ob.name, np.array([cx, cy, (z0 + z1) / 2.0]), radius, z0, z1))
        else:  # pragma: no cover - check.py knows only these two
            raise ValueError(f"{ob.name}: unknown obstacle kind {ob.kind!r}")
    return out
