"""The exact model's parameter vector: three chains of eleven parameters, in a fixed order.

``q`` is a float64 vector of length 33: chain 0's eleven parameters in the order of
:data:`FIELDS` (the order of :data:`deltakins.CHAIN_KEYS`), then chain 1's, chain 2's;
mm and degrees, absolute values (not errors).  Names are ``field_i``, e.g. ``l1_0`` or
``axis_tilt_2``; :func:`ini_name` gives the ``[CHAIN_i]KEY`` spelling of the config.

:func:`scales` gives each parameter a natural unit for conditioning and observability:
the change that moves the joint it belongs to by 1 mm (1 mm for a length; for an angle,
1 mm of arc at its lever arm: the base radius, the platform radius or the upper arm).
"""
from __future__ import annotations

import math
from typing import List, Sequence, Tuple

import numpy as np

from ..kinematics import CHAIN_KEYS, Chain, Delta

#: The eleven Chain fields, in the order of CHAIN_KEYS (the INI's order).
FIELDS: Tuple[str, ...] = tuple(CHAIN_KEYS.values())
#: Their INI keys, same order.
KEYS: Tuple[str, ...] = tuple(CHAIN_KEYS)
PER_CHAIN = len(FIELDS)
N_PARAMS = 3 * PER_CHAIN
#: Fields in degrees (the others are mm).
ANGLES = frozenset({"base_angle", "axis_yaw", "axis_tilt", "theta_offset", "platform_angle"})

INDEX = {f: k for k, f in enumerate(FIELDS)}


def names() -> List[str]:
    """``field_i`` for every entry of q."""
    return [f"{f}_{i}" for i in range(3) for f in FIELDS]


def ini_name(k: int) -> str:
    """``[CHAIN_i]KEY`` of entry k."""
    i, j = divmod(k, PER_CHAIN)
    return f"[CHAIN_{i}]{KEYS[j]}"


def unit(k: int) -> str:
    return "deg" if FIELDS[k % PER_CHAIN] in ANGLES else "mm"


def index(field: str, chain: int) -> int:
    return chain * PER_CHAIN + INDEX[field]


def vector(chains: Sequence[Chain]) -> np.ndarray:
    """q (33,) from three Chain objects."""
    chains = tuple(chains)
    if len(chains) != 3:
        raise ValueError("three chains expected")
    return np.array([getattr(c, f) for c in chains for f in FIELDS], dtype=float)


def chains(q) -> Tuple[Chain, Chain, Chain]:
    """Three Chain objects from q (33,)."""
    q = np.asarray(q, dtype=float)
    if q.shape != (N_PARAMS,):
        raise ValueError(f"parameter vector of {N_PARAMS} values expected, got shape {q.shape}")
    return tuple(Chain(**{f: float(q[i * PER_CHAIN + j]) for j, f in enumerate(FIELDS)})
                 for i in range(3))


def robot(q, like: Delta) -> Delta:
    """The exact model with parameters q, with ``like``'s nominal design and tool."""
    return like.with_chains(chains(q))


def nominal(robot_: Delta) -> np.ndarray:
    """q of the nominal design of a robot (its R, r, l1, l2), whatever its chains."""
    return vector([Chain.nominal(i, robot_.R, robot_.r, robot_.l1, robot_.l2) for i in range(3)])


def scales(q) -> np.ndarray:
    """The natural unit of each parameter (see the module doc), in its own units."""
    q = np.asarray(q, dtype=float)
    out = np.ones(N_PARAMS)
    for i in range(3):
        c = dict(zip(FIELDS, q[i * PER_CHAIN:(i + 1) * PER_CHAIN]))
        arm = {"base_angle": max(abs(c["base_radius"]), 1.0),
               "platform_angle": max(abs(c["platform_radius"]), 1.0),
               "axis_yaw": c["l1"], "axis_tilt": c["l1"], "theta_offset": c["l1"]}
        for f, lever in arm.items():
            out[index(f, i)] = math.degrees(1.0 / lever)
    return out


def invariants(q) -> np.ndarray:
    """The 24 combinations tool positions determine (8 a chain): the base-to-platform
    joint vector d = p - b (mm, 3), the actuated axis' azimuth base_angle + axis_yaw and
    its tilt (deg), the zero offset (deg), l1, l2 (mm).  Two parameter vectors with the
    same invariants put the tool in the same place for every joint vector."""
    q = np.asarray(q, dtype=float)
    out = []
    for i in range(3):
        c = dict(zip(FIELDS, q[i * PER_CHAIN:(i + 1) * PER_CHAIN]))
        gb, gp = math.radians(c["base_angle"]), math.radians(c["platform_angle"])
        b = np.array([c["base_radius"] * math.cos(gb), c["base_radius"] * math.sin(gb),
                      c["base_height"]])
        p = np.array([c["platform_radius"] * math.cos(gp), c["platform_radius"] * math.sin(gp),
                      c["platform_height"]])
        out.extend([*(p - b), c["base_angle"] + c["axis_yaw"], c["axis_tilt"],
                    c["theta_offset"], c["l1"], c["l2"]])
    return np.array(out)


INVARIANT_NAMES = [f"{n}_{i}" for i in range(3) for n in
                   ("dx", "dy", "dz", "axis_azimuth", "axis_tilt", "theta_offset", "l1", "l2")]
