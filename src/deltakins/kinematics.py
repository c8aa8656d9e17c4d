"""The rotary DELTA robot's kinematics: a thin numpy layer over the C core in csrc/.

Conventions (the seed paper's, see ARCHITECTURE in the README): base frame at the
centre of the actuated joints, z up, the platform below (z < 0); chain 0 along +x,
chains at 0, 120, 240 deg; theta = 0 is the upper arm horizontal and outward, theta > 0
raises the elbow.  Millimetres and degrees at every interface, Jacobians in mm/rad.

Points and joint vectors are the last axis of an array: ``(3,)`` for one, ``(..., 3)``
for many; columns after the third (the extra axes: A, the end-effector rotation
phi = theta4, then B C U V W, up to 9 in all) are passed through unchanged, joint n =
axis n, as LinuxCNC's rotarydeltakins passes them.  One unreachable point raises :class:`WorkspaceError`; in a batch the
point's row is NaN and nothing raises.

Input is numbers only (text, complex numbers, None are refused with a ValueError), and a
NaN or infinity anywhere in a row, the extra columns included, is a fault: the row is NaN
with the status ``DK_NONFINITE`` in a batch, a ValueError ("... is not finite") for one
point.  ``out=`` must be a writeable float64 C-contiguous numpy array of exactly the
result's shape that does not overlap the input, or is the input itself (in place).
"""
from __future__ import annotations

import enum
import numbers
import os
from dataclasses import asdict, fields
from typing import NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ._kins import ffi, lib
from ._parallel import run_split
from .config import ConfigError, Ini
from .records import record

__all__ = [
    "Chain", "Delta", "WorkspaceError", "SingularPoseError", "PoseKind",
    "Jacobians", "Singularity", "PassiveAngles", "Links", "DEFAULT_GEOMETRY",
]

#: The embedded default geometry, an industrial-size delta (mm).
DEFAULT_GEOMETRY = {"R": 163.7, "r": 43.9, "l1": 524.0, "l2": 1244.0, "lE": 0.0}

_F64 = np.dtype(np.float64)
_ELBOW = {"out": lib.DK_ELBOW_OUT, "in": lib.DK_ELBOW_IN}
_PLATFORM = {"below": lib.DK_PLATFORM_BELOW, "above": lib.DK_PLATFORM_ABOVE}
#: the world frames a Delta works in (see Delta)
FRAMES = {"seed": lib.DK_FRAME_SEED, "rotarydelta": lib.DK_FRAME_ROTARYDELTA}


def frame_of(kinematics: Optional[str]) -> str:
    """The frame of a [KINS]KINEMATICS value, as LinuxCNC's module of that name works:
    rotarydeltakins, and deltakins by default, in rotarydeltakins' frame and joint sign;
    ``deltakins conventions=seed`` in the seed's.  No value: the seed's (deltakins'
    own Python API)."""
    if kinematics is None:
        return "seed"
    return "seed" if "conventions=seed" in kinematics.split()[1:] else "rotarydelta"


class WorkspaceError(ValueError):
    """A point (or joint vector) outside what the robot can reach.

    ``point`` is the offending input, ``chains`` the 0-based chains that cannot reach
    it (empty when the failure is not one chain's, e.g. forward kinematics)."""

    def __init__(self, message: str, point: Sequence[float], chains: Tuple[int, ...] = ()):
        super().__init__(message)
        self.point = tuple(float(v) for v in point)
        self.chains = chains


class SingularPoseError(ValueError):
    """The quantity asked for does not exist at this (singular) pose."""


class PoseKind(enum.IntEnum):
    """Classification of a pose by its Jacobians (see :meth:`Delta.singularity`)."""

    REGULAR = lib.DK_REGULAR
    INVERSE_SINGULAR = lib.DK_INVERSE_SINGULAR   # det J_theta = 0: a workspace boundary
    DIRECT_SINGULAR = lib.DK_DIRECT_SINGULAR     # det J_x = 0: the platform gains a DOF
    COMBINED_SINGULAR = lib.DK_COMBINED_SINGULAR


# The named tuples the API returns, in NamedTuple's call form: its class form would
# read each string annotation (this module's, under annotations) into a ForwardRef,
# compiling it: 0.1 ms a class at every start-up.
Jacobians = NamedTuple("Jacobians", [
    ("J", np.ndarray),       # (..., 3, 3) mm/rad
    ("Jx", np.ndarray),      # (..., 3, 3) mm: row i is chain i's forearm vector
    ("Jtheta", np.ndarray),  # (..., 3) mm^2/rad: the diagonal of J_theta
])
Jacobians.__doc__ = """``J_x @ xdot = diag(J_theta) @ thetadot`` and ``xdot = J @ thetadot``."""

Singularity = NamedTuple("Singularity", [
    ("det_x", np.ndarray),      # det J_x with unit rows, in [-1, 1]
    ("det_theta", np.ndarray),  # det J_theta normalised, in [-1, 1]
    ("cond", np.ndarray),       # 2-norm condition number of J (inf at a singular pose)
    ("kind", np.ndarray),       # PoseKind values (int32); -1 where unreachable
])

Links = NamedTuple("Links", [("base", np.ndarray), ("elbow", np.ndarray), ("joint", np.ndarray)])
Links.__doc__ = """Where the robot's joints are (mm, base frame): ``base`` (3, 3) the actuated
    joints, ``elbow`` (..., 3, 3), ``joint`` (..., 3, 3) the platform joints; index -2
    is the chain."""

PassiveAngles = NamedTuple("PassiveAngles", [
    ("swing", np.ndarray),  # (..., 3) deg: forearm out of the arm plane (parallelogram shear)
    ("elbow", np.ndarray),  # (..., 3) deg: upper arm to forearm in the arm plane
])


@record(frozen=True)
class Chain:
    """One chain of the exact (minimal-parameter) model.  mm and degrees.

    The actuated joint sits at ``base_radius`` from the z axis, azimuth ``base_angle``,
    height ``base_height``.  Its axis is the tangent turned by ``axis_yaw`` about z and
    ``axis_tilt`` about the radial line.  The true joint angle is the commanded one plus
    ``theta_offset``.  The platform joint is at ``platform_radius``, ``platform_angle``,
    ``platform_height`` in the platform frame."""

    base_radius: float
    base_angle: float
    l1: float
    l2: float
    platform_radius: float
    platform_angle: float
    base_height: float = 0.0
    axis_yaw: float = 0.0
    axis_tilt: float = 0.0
    theta_offset: float = 0.0
    platform_height: float = 0.0

    @classmethod
    def nominal(cls, i: int, R: float, r: float, l1: float, l2: float) -> "Chain":
        """Chain ``i`` (0, 1, 2) of the nominal robot."""
        if i not in (0, 1, 2):
            raise ValueError(f"chain index must be 0, 1 or 2, not {i!r}")
        return cls(base_radius=R, base_angle=120.0 * i, l1=l1, l2=l2,
                   platform_radius=r, platform_angle=120.0 * i)

    def _to_c(self, out, index: int = 0) -> None:
        for f in fields(self):
            setattr(out, f.name, _number(getattr(self, f.name), f"chain {index} {f.name}"))


#: INI keys of a chain section ``[CHAIN_n]`` and the Chain field each sets.
CHAIN_KEYS = {
    "BASE_RADIUS": "base_radius", "BASE_ANGLE": "base_angle", "BASE_HEIGHT": "base_height",
    "AXIS_YAW": "axis_yaw", "AXIS_TILT": "axis_tilt", "THETA_OFFSET": "theta_offset",
    "L1": "l1", "L2": "l2", "PLATFORM_RADIUS": "platform_radius",
    "PLATFORM_ANGLE": "platform_angle", "PLATFORM_HEIGHT": "platform_height",
}


def _branch(table, name: str, what: str) -> int:
    try:
        return table[name]
    except (KeyError, TypeError):
        raise ValueError(f"{what} must be one of {sorted(table)}, not {name!r}") from None


def _refused_element(raw: np.ndarray):
    """The first element of an object array that is not a real number (text, None, a
    complex number), or ``_NOTHING``."""
    for v in raw.flat:
        if v is None or isinstance(v, (str, bytes)) or (
                isinstance(v, numbers.Complex) and not isinstance(v, numbers.Real)):
            return v
    return _NOTHING


_NOTHING = object()


def _as_array(a, what: str) -> np.ndarray:
    """``a`` as a float64 array (``a`` itself, or a view of it, when it already is one).
    Refused with a ValueError: text, complex numbers, None, ragged nesting, integers too
    large for a double, anything else numpy cannot make real numbers of."""
    try:
        raw = np.asarray(a)
    except (TypeError, ValueError) as exc:  # ragged lists
        raise ValueError(f"{what} must be an array of numbers: {exc}") from None
    kind = raw.dtype.kind
    if kind == "O":
        bad = _refused_element(raw)
        if bad is not _NOTHING:
            raise ValueError(f"{what} must be numbers, not {type(bad).__name__} {bad!r:.40}")
    elif kind in "US":
        raise ValueError(f"{what} must be numbers, not text ({raw.dtype})")
    elif kind not in "biuf":
        raise ValueError(f"{what} must be real numbers, not {raw.dtype}")
    try:
        return raw.astype(_F64, copy=False)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{what} must be numbers: {exc}") from None


MAX_COLUMNS = 9  # x y z and six extra axes (A B C U V W), LinuxCNC's nine


def _rows_of(arr: np.ndarray, what: str) -> Tuple[np.ndarray, Tuple[int, ...], Optional[np.ndarray]]:
    """(n, 3) float64 C-contiguous rows of the float64 array ``arr`` (a view when ``arr``
    is C-contiguous with 3 columns), the leading shape, and the columns after the third
    (..., k) if it has them.  A row with one of those not finite gets a NaN x (in a
    copy), so that the C core gives it the non-finite status and NaN results, as a
    non-finite x, y or z."""
    if arr.ndim == 0 or not 3 <= arr.shape[-1] <= MAX_COLUMNS:
        raise ValueError(f"{what} must have 3 (to {MAX_COLUMNS}) values in the last axis, "
                         f"got shape {arr.shape}")
    extra = None
    if arr.shape[-1] > 3:
        extra = arr[..., 3:].copy()
        arr = arr[..., :3]
    rows = np.ascontiguousarray(arr).reshape(-1, 3)
    if extra is not None:
        bad = ~np.isfinite(extra.reshape(rows.shape[0], extra.shape[-1])).all(axis=1)
        if bad.any():
            rows = rows.copy()  # (a view of the caller's array when there is one row)
            rows[bad, 0] = np.nan
    return rows, arr.shape[:-1], extra


def _as_rows(a, what: str) -> Tuple[np.ndarray, Tuple[int, ...], Optional[np.ndarray]]:
    """:func:`_rows_of` of ``a`` converted by :func:`_as_array`."""
    return _rows_of(_as_array(a, what), what)


def _data(arr: np.ndarray) -> int:
    return arr.__array_interface__["data"][0]


def _overlaps(a: np.ndarray, b: np.ndarray) -> bool:
    try:
        return bool(np.shares_memory(a, b, max_work=1_000_000))
    except np.exceptions.TooHardError:  # (strides too tangled to tell): assume they do
        return True


def _checked_out(out, shape: Tuple[int, ...], given: np.ndarray) -> np.ndarray:
    """``out`` if it may take a result of ``shape`` computed from the float64 input
    ``given``: a writeable float64 C-contiguous numpy array of exactly that shape that
    does not overlap the input, or is exactly the input (in place).  ValueError else:
    writing into anything else would crash (read-only memory), convert silently, or
    overwrite input rows before the C core has read them."""
    wanted = f"out must be a writeable C-contiguous float64 numpy array of shape {shape}"
    if type(out) not in (np.ndarray, np.memmap):
        raise ValueError(f"{wanted}, not {type(out).__name__}")
    problems = []
    if out.dtype != _F64:
        problems.append(f"its dtype is {out.dtype}")
    if out.shape != shape:
        problems.append(f"its shape is {out.shape}")
    if not out.flags.c_contiguous:
        problems.append("it is not C-contiguous")
    if not out.flags.writeable:
        problems.append("it is read-only")
    if problems:
        raise ValueError(f"{wanted}: {', '.join(problems)}")
    in_place = (_data(given) == _data(out) and given.shape == out.shape
                and given.strides == out.strides)
    if not in_place and out.size and _overlaps(out, given):
        raise ValueError(f"{wanted} that does not overlap the input: it shares memory with "
                         "it (in place, out must be the input array itself)")
    return out


def _ptr(arr: np.ndarray, ctype: str = "double[]"):
    """A C pointer into a C-contiguous array's memory (no copy), for the C core to read."""
    return ffi.from_buffer(ctype, arr)


def _out(arr: np.ndarray, ctype: str = "double[]"):
    """A C pointer the C core writes through: refused (by cffi) for read-only memory."""
    return ffi.from_buffer(ctype, arr, require_writable=True)


def _number(value, name: str) -> float:
    """A constructor's or keyword's scalar as a float (ValueError naming it if it is not
    a real number)."""
    if isinstance(value, (str, bytes)) or value is None:
        raise ValueError(f"{name} must be a number, not {value!r:.40}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a number, not {value!r:.40}") from None


def _chains_of(mask: int) -> Tuple[int, ...]:
    return tuple(i for i in range(3) if mask >> i & 1)


class Delta:
    """A rotary DELTA robot: nominal geometry, or the exact model with per-chain errors.

    >>> robot = Delta()                       # the embedded default geometry
    >>> robot.inverse([0, 0, -900])           # deg
    >>> robot.forward([20, 20, 20])           # mm
    """

    def __init__(self, R: float = DEFAULT_GEOMETRY["R"], r: float = DEFAULT_GEOMETRY["r"],
                 l1: float = DEFAULT_GEOMETRY["l1"], l2: float = DEFAULT_GEOMETRY["l2"],
                 lE: float = DEFAULT_GEOMETRY["lE"], *, chains: Optional[Sequence[Chain]] = None,
                 frame: str = "seed"):
        """Nominal robot from R (base radius), r (platform radius), l1 (upper arm), l2
        (forearm), lE (tool length below the platform), all mm.  With ``chains`` (three
        :class:`Chain`), the exact model; R, r, l1, l2 then name its nominal design.

        ``frame``: the world frame and joint sign of its points and angles: ``"seed"``
        (the seed's: chain 0 on +x, theta > 0 raises the elbow) or ``"rotarydelta"``
        (LinuxCNC's rotarydeltakins: (x, y) = (y_seed, -x_seed), theta = -theta_seed).
        The chains' parameters are in the seed's frame either way."""
        R, r, l1, l2, lE = (_number(v, name) for v, name in
                            ((R, "R"), (r, "r"), (l1, "l1"), (l2, "l2"), (lE, "lE")))
        if chains is None:
            chains = [Chain.nominal(i, R, r, l1, l2) for i in range(3)]
        chains = tuple(chains)
        if len(chains) != 3 or not all(isinstance(c, Chain) for c in chains):
            raise TypeError("chains must be three Chain objects")
        self._nominal = {"R": R, "r": r, "l1": l1, "l2": l2}
        self._chains = chains
        self._lE = lE
        if frame not in FRAMES:
            raise ValueError(f"frame must be one of {', '.join(map(repr, FRAMES))}, not {frame!r}")
        self._frame = frame
        params = ffi.new("dk_chain_params[3]")
        for i, (c, p) in enumerate(zip(chains, params)):
            c._to_c(p, i)
        self._model = ffi.new("dk_model *")
        status = lib.dk_model_init_frame(self._model, params, self._lE, FRAMES[frame])
        if status != lib.DK_OK:
            raise ValueError(f"bad geometry: {self._describe()}: lengths must be positive and "
                             "finite, axis errors below 90 deg, offsets within 180 deg")

    # -- construction ----------------------------------------------------------------

    @classmethod
    def exact(cls, chains: Sequence[Chain], lE: float = 0.0, *, frame: str = "seed") -> "Delta":
        """The exact model from three chains; the nominal R, r, l1, l2 are their means."""
        chains = tuple(chains)
        if len(chains) != 3 or not all(isinstance(c, Chain) for c in chains):
            raise TypeError("chains must be three Chain objects")
        mean = lambda name: sum(_number(getattr(c, name), f"chain {i} {name}")  # noqa: E731
                                for i, c in enumerate(chains)) / 3.0
        return cls(mean("base_radius"), mean("platform_radius"), mean("l1"), mean("l2"),
                   lE, chains=chains, frame=frame)

    def with_frame(self, frame: str) -> "Delta":
        """The same robot in another world frame (see Delta): its points turned about
        z and its angles' sign as that frame has them."""
        return Delta(**self._nominal, lE=self._lE, chains=self._chains if self.is_exact else None,
                     frame=frame)

    def with_chains(self, chains: Sequence[Chain]) -> "Delta":
        """The same robot (nominal design, tool) with other chain parameters."""
        return Delta(**self._nominal, lE=self._lE, chains=chains, frame=self._frame)

    @classmethod
    def from_ini(cls, path: "str | os.PathLike[str] | Ini") -> "Delta":
        """Read ``[KINS]`` (R, r, l1, l2, optional lE) and, for the exact model, any
        ``[CHAIN_0]``..``[CHAIN_2]`` sections (keys in :data:`CHAIN_KEYS`, defaulting to
        the nominal chain).  Raises :class:`~deltakins.config.ConfigError`."""
        ini = path if isinstance(path, Ini) else Ini.read(path)
        geo = {k: ini.number("KINS", k) for k in ("R", "r", "l1", "l2")}
        lE = ini.number("KINS", "lE", 0.0)
        kind = ini.get("KINS", "KINEMATICS")
        if kind is not None and kind.split()[0] not in ("deltakins", "rotarydeltakins"):
            raise ConfigError(ini.path, ini.line_of("KINS", "KINEMATICS"),
                              f"[KINS]KINEMATICS = {kind!r}: only rotarydeltakins/deltakins")
        chains = []
        exact = False
        for i in range(3):
            section = f"CHAIN_{i}"
            values = asdict(Chain.nominal(i, **geo))
            if ini.has_section(section):
                exact = True
                for key, _, line in ini.sections[section]:
                    if key not in CHAIN_KEYS:
                        raise ConfigError(ini.path, line, f"[{section}] unknown key {key!r} "
                                          f"(known: {', '.join(CHAIN_KEYS)})")
                    values[CHAIN_KEYS[key]] = ini.number(section, key)
            chains.append(Chain(**values))
        try:
            return cls(**geo, lE=lE, chains=chains if exact else None, frame=frame_of(kind))
        except ValueError as exc:
            raise ConfigError(ini.path, ini.line_of("KINS"), str(exc)) from None

    # -- attributes ------------------------------------------------------------------

    R = property(lambda self: self._nominal["R"], doc="base radius, mm")
    r = property(lambda self: self._nominal["r"], doc="platform radius, mm")
    l1 = property(lambda self: self._nominal["l1"], doc="upper arm length, mm")
    l2 = property(lambda self: self._nominal["l2"], doc="forearm length, mm")
    lE = property(lambda self: self._lE, doc="tool length below the platform, mm")
    chains = property(lambda self: self._chains, doc="the three Chain parameter sets")
    frame = property(lambda self: self._frame,
                     doc="the world frame and joint sign: 'seed' or 'rotarydelta'")

    @property
    def is_exact(self) -> bool:
        """True when the chains differ from the nominal design's."""
        nominal = [Chain.nominal(i, self.R, self.r, self.l1, self.l2) for i in range(3)]
        return list(self._chains) != nominal

    def _describe(self) -> str:
        g = self._nominal
        return f"R={g['R']:g} r={g['r']:g} l1={g['l1']:g} l2={g['l2']:g} lE={self._lE:g}"

    def __repr__(self) -> str:
        kind = "exact " if self.is_exact else ""
        frame = "" if self._frame == "seed" else f", {self._frame} frame"
        return f"<Delta {kind}{self._describe()} mm{frame}>"

    # -- inverse and forward ---------------------------------------------------------

    def inverse(self, points, *, elbow: str = "out", out: Optional[np.ndarray] = None) -> np.ndarray:
        """Joint angles (deg, in (-180, 180]) of tool points (mm), ``(..., 3)``.

        ``elbow="out"`` takes the seed's first solution (the larger angle, elbow outside
        the line from joint to platform), ``"in"`` the other.  Unreachable rows of a batch
        are NaN; a single unreachable point raises :class:`WorkspaceError`.  ``out``: see
        the module doc (``out=points`` computes in place)."""
        branch = _branch(_ELBOW, elbow, "elbow")
        if out is None and type(points) in (list, tuple) and len(points) == 3:
            fast = self._one(lib.dk_inverse1, points, branch)
            if fast is not None:
                return self._check_one(fast, points, "inverse")
        return self._batch(lib.dk_inverse, points, branch, out, "inverse", "points")

    def forward(self, joints, *, platform: str = "below", out: Optional[np.ndarray] = None) -> np.ndarray:
        """Tool points (mm) of joint angles (deg), ``(..., 3)``.

        ``platform="below"`` takes the assembly with the platform below the elbows (the
        seed's figure 9a), ``"above"`` the mirror one.  Joint vectors that cannot be
        assembled give NaN rows in a batch and :class:`WorkspaceError` for one, as do
        angles beyond 1e15 deg (where a double no longer resolves a degree)."""
        branch = _branch(_PLATFORM, platform, "platform")
        if out is None and type(joints) in (list, tuple) and len(joints) == 3:
            fast = self._one(lib.dk_forward1, joints, branch)
            if fast is not None:
                return self._check_one(fast, joints, "forward")
        return self._batch(lib.dk_forward, joints, branch, out, "forward", "joints")

    def inverse_status(self, points, *, elbow: str = "out") -> Tuple[np.ndarray, np.ndarray]:
        """``(theta, status)``: the batch inverse (the extra columns passed through, as
        :meth:`inverse`) and each point's C status code."""
        return self._with_status(lib.dk_inverse, points, _branch(_ELBOW, elbow, "elbow"), "points")

    def forward_status(self, joints, *, platform: str = "below") -> Tuple[np.ndarray, np.ndarray]:
        """``(xyz, status)``: the batch forward and each joint vector's status code."""
        return self._with_status(lib.dk_forward, joints, _branch(_PLATFORM, platform, "platform"),
                                 "joints")

    def _one(self, fn, values, branch):
        buf = ffi.new("double[3]")
        try:
            status = fn(self._model, values[0], values[1], values[2], buf, branch)
        except (TypeError, OverflowError):
            return None  # not three doubles: let the array path explain or batch
        return status, buf

    def _check_one(self, result, given, what):
        status, buf = result
        if status != lib.DK_OK:
            self._raise(status, given, what)
        return np.array((buf[0], buf[1], buf[2]))

    def _raise(self, status: int, given, what: str):
        """Raise the exception of one point's (or joint vector's) status.  ``what``: the
        function ("inverse", "forward", "jacobian"...); forward's input is joint angles,
        every other's a tool point."""
        code = status & lib.DK_CODE_MASK
        values = np.asarray(given, dtype=float).ravel()[:4]
        point = tuple(float(v) for v in values[:3])
        shown = ", ".join(f"{v:g}" for v in values)
        joints = what == "forward"
        if code == lib.DK_NONFINITE:
            raise ValueError(f"{what}: input ({shown}) is not finite")
        if code == lib.DK_SINGULAR:
            raise SingularPoseError(f"{what}: ({shown}) is a singular pose")
        if code == lib.DK_OUT_OF_RANGE:
            if joints:
                raise WorkspaceError(f"joint angles ({shown}) deg are out of range "
                                     "(|angle| > 1e15 deg)", point)
            raise WorkspaceError(f"point ({shown}) mm is outside the workspace: beyond "
                                 "1e75 mm from the origin", point, (0, 1, 2))
        chains = _chains_of(status >> lib.DK_CHAIN_SHIFT)
        if joints:
            raise WorkspaceError(f"joint angles ({shown}) deg cannot be assembled: the "
                                 "forearms do not reach a common platform point", point, chains)
        if code != lib.DK_UNREACHABLE or not chains:  # (no other status is defined)
            raise ValueError(f"{what}: ({shown}): status {status} of the C core")
        names = ", ".join(str(c) for c in chains)
        raise WorkspaceError(f"point ({shown}) mm is outside the workspace: chain"
                             f"{'s' if len(chains) > 1 else ''} {names} cannot reach it",
                             point, chains)

    def _run(self, fn, rows: np.ndarray, branch: int, out_rows: np.ndarray, status: Optional[np.ndarray]):
        """fn (dk_inverse or dk_forward) over all rows, split across threads if large."""
        def call(lo: int, hi: int) -> int:
            st = _out(status[lo:hi], "int32_t[]") if status is not None else ffi.NULL
            return fn(self._model, hi - lo, _ptr(rows[lo:hi]), _out(out_rows[lo:hi]), st, branch)
        return run_split(rows.shape[0], call)

    def _batch(self, fn, values, branch, out, what, noun):
        arr = _as_array(values, noun)
        rows, lead, extra = _rows_of(arr, noun)
        ncols = 3 if extra is None else 3 + extra.shape[-1]
        single = len(lead) == 0
        status = np.empty(rows.shape[0], np.int32) if single else None
        if out is None:
            res = np.empty(lead + (ncols,), _F64)
        else:
            res = _checked_out(out, lead + (ncols,), arr)
            if single:
                arr = arr.copy()  # for the message: in place, the result overwrites the point
        if extra is None:
            self._run(fn, rows, branch, res.reshape(-1, 3), status)
        else:  # rows and extra are copies: res may be the input
            tmp = np.empty_like(rows)
            self._run(fn, rows, branch, tmp, status)
            res[..., :3] = tmp.reshape(lead + (3,))
            res[..., 3:] = np.where(np.isnan(res[..., :1]), np.nan, extra)
        if single and status[0] != lib.DK_OK:
            self._raise(int(status[0]), arr, what)
        return res

    def _with_status(self, fn, values, branch, noun):
        rows, lead, extra = _as_rows(values, noun)
        res = np.empty(lead + (3,), _F64)
        status = np.empty(lead, np.int32)
        self._run(fn, rows, branch, res.reshape(-1, 3), status.reshape(-1))
        if extra is not None:
            res = np.concatenate([res, np.where(np.isnan(res[..., :1]), np.nan, extra)], axis=-1)
        return res, status

    # -- Jacobians, singularities, passive joints ------------------------------------

    def jacobian(self, points, *, elbow: str = "out") -> np.ndarray:
        """The overall Jacobian J at tool points: ``xdot [mm/s] = J @ thetadot [rad/s]``.

        ``(3,)`` gives ``(3, 3)``, ``(..., 3)`` gives ``(..., 3, 3)``.  One point at a
        direct singularity raises :class:`SingularPoseError`; batches give NaN there."""
        return self.jacobians(points, elbow=elbow).J

    def jacobians(self, points, *, elbow: str = "out") -> Jacobians:
        """J, J_x and the diagonal of J_theta at tool points (see :class:`Jacobians`)."""
        branch = _branch(_ELBOW, elbow, "elbow")
        arr = _as_array(points, "points")
        rows, lead, _ = _rows_of(arr, "points")
        n = rows.shape[0]
        J = np.empty(lead + (3, 3), _F64)
        Jx = np.empty(lead + (3, 3), _F64)
        Jt = np.empty(lead + (3,), _F64)
        status = np.empty(n, np.int32)
        J9, Jx9, Jt3 = J.reshape(-1, 9), Jx.reshape(-1, 9), Jt.reshape(-1, 3)
        run_split(n, lambda lo, hi: lib.dk_jacobian(
            self._model, hi - lo, _ptr(rows[lo:hi]), branch, _out(J9[lo:hi]), _out(Jx9[lo:hi]),
            _out(Jt3[lo:hi]), _out(status[lo:hi], "int32_t[]")))
        if not lead and status[0] != lib.DK_OK:
            self._raise(int(status[0]), arr, "jacobian")
        return Jacobians(J, Jx, Jt)

    def singularity(self, points, *, tol: float = 1e-6, elbow: str = "out") -> Singularity:
        """Singularity analysis at tool points (see :class:`Singularity`): a pose is
        inverse singular where a chain's normalised J_theta entry is below ``tol`` in
        magnitude, direct singular where the normalised det J_x is."""
        branch = _branch(_ELBOW, elbow, "elbow")
        tol = _number(tol, "tol")
        if not (0.0 <= tol < 1.0):
            raise ValueError(f"tol must be in [0, 1), not {tol!r}")
        arr = _as_array(points, "points")
        rows, lead, _ = _rows_of(arr, "points")
        n = rows.shape[0]
        det_x, det_t, cond = (np.empty(lead, _F64) for _ in range(3))
        kind = np.empty(lead, np.int32)
        status = np.empty(n, np.int32)
        flat = [a.reshape(-1) for a in (det_x, det_t, cond, kind)]
        run_split(n, lambda lo, hi: lib.dk_singularity(
            self._model, hi - lo, _ptr(rows[lo:hi]), branch, tol,
            *(_out(a[lo:hi]) for a in flat[:3]), _out(flat[3][lo:hi], "int32_t[]"),
            _out(status[lo:hi], "int32_t[]")))
        if not lead and status[0] != lib.DK_OK:
            self._raise(int(status[0]), arr, "singularity")
        return Singularity(det_x, det_t, cond, kind)

    def condition_number(self, points, *, elbow: str = "out") -> np.ndarray:
        """2-norm condition number of J (dimensionless: J is mm/rad throughout)."""
        return self.singularity(points, elbow=elbow).cond

    def links(self, points, joints=None) -> Links:
        """The joint positions of the arms at tool points (..., 3 to 9); ``joints``
        (deg), if already known, saves the inverse kinematics (the elbows then come
        from the joints, the platform joints from the points).  A point (or joint
        vector) with a value that is not finite, its extra ones included, has NaN there; with
        joints None, one such point raises."""
        pts = _as_array(points, "points")
        if pts.ndim == 0 or not 3 <= pts.shape[-1] <= MAX_COLUMNS:
            raise ValueError(f"points must have 3 (to {MAX_COLUMNS}) values in the last axis, "
                             f"got shape {pts.shape}")
        if joints is None:
            theta = self.inverse(pts)[..., :3]  # (one non-finite point raises here)
        else:
            theta = _as_array(joints, "joints")
            if theta.shape[:-1] != pts.shape[:-1] or not 3 <= theta.shape[-1] <= MAX_COLUMNS:
                raise ValueError(f"joints must have the shape of points, (..., 3 to {MAX_COLUMNS}): got "
                                 f"{theta.shape} for points {pts.shape}")
            # the elbows come from the joints alone: a non-finite joint vector (its extra
            # values too) has none
            theta = np.where(np.isfinite(theta).all(axis=-1)[..., None], theta[..., :3], np.nan)
        # the platform joints come from the points alone: likewise
        pts = np.where(np.isfinite(pts).all(axis=-1)[..., None], pts[..., :3], np.nan)
        platform = pts + np.array([0.0, 0.0, self._lE])
        base = np.empty((3, 3))
        elbow = np.empty(pts.shape[:-1] + (3, 3))
        joint = np.empty_like(elbow)
        for i in range(3):
            c = self._model.chain[i]
            b = np.array(list(c.base))
            e1, e2 = np.array(list(c.e1)), np.array(list(c.e2))
            t = np.radians(theta[..., i] + c.offset)[..., None]
            base[i] = b
            elbow[..., i, :] = b + c.l1 * (np.cos(t) * e1 + np.sin(t) * e2)
            joint[..., i, :] = platform + np.array(list(c.joint))
        return Links(base, elbow, joint)

    def passive_angles(self, points, *, elbow: str = "out") -> PassiveAngles:
        """Passive joint angles per chain at tool points, deg (see :class:`PassiveAngles`).

        ``swing``: the forearm's angle out of the arm plane (normal to the actuated
        axis), positive towards the axis direction; ``elbow``: the angle at the elbow
        from the upper arm to the forearm, in the arm plane, positive for the elbow-out
        assembly, +-180 with the arm stretched."""
        branch = _branch(_ELBOW, elbow, "elbow")
        arr = _as_array(points, "points")
        rows, lead, _ = _rows_of(arr, "points")
        n = rows.shape[0]
        swing = np.empty(lead + (3,), _F64)
        el = np.empty(lead + (3,), _F64)
        status = np.empty(n, np.int32)
        sw3, el3 = swing.reshape(-1, 3), el.reshape(-1, 3)
        run_split(n, lambda lo, hi: lib.dk_passive(
            self._model, hi - lo, _ptr(rows[lo:hi]), branch, _out(sw3[lo:hi]), _out(el3[lo:hi]),
            _out(status[lo:hi], "int32_t[]")))
        if not lead and status[0] != lib.DK_OK:
            self._raise(int(status[0]), arr, "passive_angles")
        return PassiveAngles(swing, el)
