"""``deltakins calibrate --plan N``: N measurement poses that make the parameters best
identifiable, as a G-code program that visits them.

The candidates are poses the config allows (:mod:`.poses`: reachable, regular, within
the joint and passive limits, clear of the obstacles); the N are chosen D-optimally
(:func:`.observability.select_poses`: the largest det J^T J of the scaled
identification Jacobian of the identifiable parameters, i.e. the largest observability
index O1), ordered into a short tour from the home pose, and written as a program
LinuxCNC accepts (G21 G90, G61 exact path, G1 moves at a moderate feed, a G4 dwell at
each pose for the measurement, a comment naming each pose and its joint angles).  The
whole program is then verified with ``deltakins check`` (the moves between the poses
too); a pose whose move fails is replaced and the program made again.
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import field
from typing import Dict, List, Optional, Sequence

import numpy as np

from . import identify
from . import observability as obs
from . import params as P
from . import poses as PS
from .fit import structure
from ..records import record

#: candidates drawn per pose asked for (at least CANDIDATES_MIN)
CANDIDATES_PER_POSE = 10
CANDIDATES_MIN = 1500


class PlanError(ValueError):
    """The config's limits leave too few valid poses for the plan asked for."""


@record
class Plan:
    """A planned set of calibration poses, its G-code, and its observability."""
    program: str                      # the G-code text
    joints: np.ndarray                # (N, 3) deg, in the program's order
    points: np.ndarray                # (N, 3) mm
    lines: List[int]                  # the program line of each pose's move
    observability: Dict[str, float]   # O1..O4 and cond of the plan
    random: Dict[str, float]          # the same for N random valid poses, for comparison
    candidates: int
    replaced: int = 0                 # poses replaced after the program check
    notes: List[str] = field(default_factory=list)


def _home(cfg) -> np.ndarray:
    home = [cfg.ini.number(f"JOINT_{j}", "HOME", 0.0) for j in range(3)]
    return np.asarray(cfg.robot.forward(home), dtype=float)


def _tour(points: np.ndarray, start: np.ndarray) -> List[int]:
    """An order of the points for a short closed tour from start and back: nearest
    neighbour, then 2-opt improvements."""
    n = len(points)
    nodes = np.vstack([start[None], points])
    D = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=2)
    tour = [0]
    left = set(range(1, n + 1))
    while left:
        k = min(left, key=lambda j: D[tour[-1], j])
        left.remove(k)
        tour.append(k)
    improved = True
    while improved and n > 2:
        improved = False
        for i in range(1, n):
            a, b = tour[i - 1], tour[i]
            for j in range(i + 1, n + 1):
                c, d = tour[j], tour[(j + 1) % (n + 1)]
                if D[a, c] + D[b, d] - D[a, b] - D[c, d] < -1e-9:
                    tour[i:j + 1] = tour[i:j + 1][::-1]
                    b = tour[i]
                    improved = True
    return [k - 1 for k in tour[1:]]


def _measures(J: np.ndarray, n: int) -> Dict[str, float]:
    s = np.linalg.svd(J.reshape(-1, J.shape[-1]), compute_uv=False)
    out = obs.indices(s, n)
    out["cond"] = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    return out


def _plain(value: float) -> str:
    """A G-code number: no exponent (G-code has none), at most 6 decimals."""
    return f"{value:.6f}".rstrip("0").rstrip(".") or "0"


def program_text(joints: np.ndarray, points: np.ndarray, home: np.ndarray, *, dwell: float,
                 feed: float, header: List[str], via: Sequence[bool] = ()) -> tuple:
    """(text, the line of each pose's move, the line of each via-home move or 0).
    ``via[k]``: go to pose k through the home pose instead of straight from pose k-1."""
    out = [f"({h})" for h in header]
    out += ["G21 G90 G17 G94 (mm, absolute, XY plane, feed per minute)",
            "G61 (exact path: stop at every pose)",
            f"F{feed:.0f}",
            f"G1 X{home[0]:.3f} Y{home[1]:.3f} Z{home[2]:.3f} A0 (start at the home pose)"]
    lines, via_lines = [], []
    for k, (th, x) in enumerate(zip(joints, points)):
        out.append(f"(pose {k + 1} of {len(points)}: joints {th[0]:.4f} {th[1]:.4f} {th[2]:.4f} deg)")
        if k < len(via) and via[k] and k > 0:
            out.append(f"G1 X{home[0]:.3f} Y{home[1]:.3f} Z{home[2]:.3f} (by way of the home pose)")
            via_lines.append(len(out))
        else:
            via_lines.append(0)
        out.append(f"G1 X{x[0]:.4f} Y{x[1]:.4f} Z{x[2]:.4f}")
        lines.append(len(out))
        out.append(f"G4 P{_plain(dwell)} (measure pose {k + 1} now)")
    out += [f"G1 X{home[0]:.3f} Y{home[1]:.3f} Z{home[2]:.3f} (back to the home pose)", "M2"]
    return "\n".join(out) + "\n", lines, via_lines


def plan(config, n: int, *, seed: int = 0, dwell: float = 2.0, feed: float = 6000.0,
         candidates: Optional[int] = None, rounds: int = 10) -> Plan:
    """N measurement poses for the config's robot (see the module doc)."""
    from ..check import check_program

    if n < 1:
        raise PlanError(f"--plan needs a number of poses >= 1, not {n}")
    cfg = PS.check_config(config)
    robot = cfg.robot
    rng = np.random.default_rng(seed)
    home = _home(cfg)
    want = candidates or max(CANDIDATES_MIN, CANDIDATES_PER_POSE * n)
    th, x = PS.candidates(cfg, want, rng, hub=home)
    if len(th) < n:
        raise PlanError(f"only {len(th)} valid poses found within the config's limits, "
                        f"{n} asked for")
    _, _, free = structure(robot)
    q = P.vector(robot.chains)
    scale = P.scales(q)
    J = identify.jacobian(q, th, x, robot.lE)[:, :, free] * scale[free]
    period = cfg.ini.number("EMCMOT", "SERVO_PERIOD", 1e6) * 1e-9
    header = [f"deltakins calibrate --plan {n}: measurement poses chosen for identifiability",
              f"config: {cfg.ini.path}",
              f"{int(free.sum())} identifiable parameters; the poses maximise det J^T J, index O1",
              "At each pose the program dwells: measure the tool point in the base frame",
              "and record a row j0,j1,j2,x,y,z: the commanded joint angles, deg, and the point, mm"]
    banned: set = set()
    via: set = set()   # candidates reached by way of the home pose
    replaced = 0
    notes: List[str] = []
    order: List[int] = []
    for _ in range(rounds):
        allowed = np.array([k for k in range(len(th)) if k not in banned])
        if len(allowed) < n:
            raise PlanError(f"too few poses whose moves pass the check: {len(allowed)} of "
                            f"{n} asked for")
        if not order or len(order) < n:
            keep = [k for k in order if k not in banned]
            chosen = [int(allowed[k]) for k in obs.select_poses(
                J[allowed], n, first=[int(np.flatnonzero(allowed == k)[0]) for k in keep])]
            order = [chosen[k] for k in _tour(x[chosen], home)]
        text, lines, via_lines = program_text(th[order], x[order], home, dwell=dwell, feed=feed,
                                              header=header, via=[k in via for k in order])
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "plan.ngc")
            with open(path, "w") as fh:
                fh.write(text)
            violations = check_program(path, cfg, start=tuple(np.append(home, 0.0)),
                                       period=period)
        if not violations:
            rand = rng.choice(len(th), n, replace=False)
            return Plan(text, th[order], x[order], lines, _measures(J[order], n),
                        _measures(J[rand], n), len(th), replaced, notes)
        to_pose = {ln: order[k] for k, ln in enumerate(lines)}
        via_to = {ln: order[k] for k, ln in enumerate(via_lines) if ln}
        for v in violations:
            if v.line in to_pose and to_pose[v.line] not in via:
                via.add(to_pose[v.line])          # straight from the last pose failed
                continue
            k = to_pose.get(v.line, via_to.get(v.line, order[-1]))
            if k not in banned:                    # even its move from home fails
                banned.add(k)
                replaced += 1
                notes.append(f"replaced a pose: {v.message}")
        order = [k for k in order if k not in banned]
    raise PlanError(f"could not plan {n} poses whose moves all pass the check in {rounds} rounds")
