"""``deltakins ik`` and ``deltakins fk``: the kinematics of one point, of one pose."""
from __future__ import annotations

from typing import TYPE_CHECKING

from . import EXIT_OK

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics import Delta


def _robot(args) -> Delta:
    from ..kinematics import Delta
    from ..pipeline import machine_robot

    return machine_robot(args.config) if args.config else Delta()


def _fmt(values) -> str:
    # round first so that -1e-13 prints as 0.0000000000, not -0.0000000000
    return " ".join(f"{round(float(v), 10) + 0.0:.10f}" for v in values)


def cmd_ik(args) -> int:
    theta = _robot(args).inverse([args.x, args.y, args.z], elbow=args.elbow)
    print(_fmt(theta))
    return EXIT_OK


def cmd_fk(args) -> int:
    xyz = _robot(args).forward([args.t1, args.t2, args.t3], platform=args.platform)
    print(_fmt(xyz))
    return EXIT_OK
