"""What every INI key deltakins reads means, and the value it must have.

:func:`validate` checks an :class:`~deltakins.config.Ini` against :data:`SECTIONS`
once, when the file is read (``Ini.read``), so that the modules that read the keys
(kinematics, check, run, the planner, stepdir, the HAL files' ``[SECTION]KEY``, the
workspace scan, calibration, the virtual robot) get values that mean something and
need not check them again.  A broken rule is a :class:`ConfigError`
``FILE:LINE: [SECTION]KEY = VALUE ...`` at the line of the key that breaks it.

The rules:

* a key the table lists is checked where it is given (a missing key is the reader's
  business: it knows whether it needs it and what its default is);
* keys and sections the table does not list are ignored, as a LinuxCNC INI has many
  that deltakins does not use; but deltakins' own sections (``[CHAIN_n]``,
  ``[OBSTACLE_n]``) are closed: a key there that nothing reads is a typing error;
* a key is read where it is first given (LinuxCNC's rule), so a second occurrence of
  a key that takes one value is refused rather than silently ignored
  (``[HAL]HALFILE`` repeats: every occurrence counts);
* an empty value (``KEY =``) of a key the table lists is refused (LinuxCNC takes it
  for an absent key; here it is more likely a value forgotten);
* numbers are C's (strtod: ``12``, ``-1.5``, ``2e-3``); NaN and infinities are
  refused; integers (periods and times in ns, counts) are decimal digits, as the
  HAL's ``loadrt``/``setp`` and LinuxCNC's module parameters read them.

Rules across keys (blamed on the first key named): MIN_LIMIT < MAX_LIMIT and HOME
between them, MIN_FERROR <= FERROR, ELBOW_MIN < ELBOW_MAX, an obstacle's Z_MIN < Z_MAX
and MIN <= MAX, BASE_PERIOD <= SERVO_PERIOD (equal, or BASE_PERIOD = 0: no faster
thread, as LinuxCNC's motmod).  There is no divisor rule between the periods: the HAL
runs each thread on the multiples of its own period (hal.simtime._SimulatedTime._run_threads), where
LinuxCNC rounds the servo period to a multiple of the base period.

Bounds that are not physical ones keep the arithmetic finite: lengths within the C
model's 1e9 mm (csrc/kins/dk_chain.h, DK_MAX_LENGTH), rates within 1e12 units/s, times in
ns within an int64.  :func:`describe` lists the table, a line per key.
"""
from __future__ import annotations

import math
import re
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from . import limits
from .config import ConfigError
from .records import record

#: The C model's bound on lengths and radii, mm (csrc/kins/dk_chain.h DK_MAX_LENGTH).
MAX_LENGTH = 1e9
#: The C kernels' bound on joint angles, deg (csrc/kins/dk_chain.h DK_MAX_ANGLE).
MAX_ANGLE = 1e15
#: Speeds, accelerations, torques: beyond any machine (1e12 mm/s is 3000 times the
#: speed of light), and squares of them stay finite.
MAX_RATE = 1e12
#: Seconds that fit an int64 count of ns, with room (2**63 ns is 292 years).
MAX_SECONDS = 1e9
#: LinuxCNC's [RS274NGC]SUBROUTINE_PATH holds at most 10 folders.
MAX_SUBROUTINE_DIRS = 10

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_INTEGER = re.compile(r"[+-]?\d+\Z")


class Bad(ValueError):
    """A value that breaks its key's rule: the text says how (``must be > 0 mm``).
    ``syntax``: it is not the kind of value at all (the key's reason does not apply)."""

    def __init__(self, problem: str, syntax: bool = False):
        super().__init__(problem)
        self.syntax = syntax


# -- the kinds of value --------------------------------------------------------------------

def _g(x: float) -> str:
    return f"{x:g}"


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise Bad("is not a number", syntax=True) from None
    if not math.isfinite(value):
        raise Bad("is not finite", syntax=True)
    if not _NUMBER.match(text):
        raise Bad("is not a number as C reads one (digits, '.', an exponent)", syntax=True)
    return value


@record(frozen=True)
class Real:
    """A finite number in [lo, hi] (an end ``open`` excludes it); ``nonzero``."""
    lo: Optional[float] = None
    hi: Optional[float] = None
    unit: str = ""
    lo_open: bool = False
    hi_open: bool = False
    nonzero: bool = False

    def parse(self, text: str) -> float:
        value = _number(text)
        below = self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo))
        above = self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi))
        if below or above or (self.nonzero and value == 0):
            raise Bad(f"must be {self.describe()}")
        return value

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.nonzero:
            return f"nonzero and within +-{_g(self.hi)}{unit}"
        low = f"{'>' if self.lo_open else '>='} {_g(self.lo)}" if self.lo is not None else ""
        high = f"{'<' if self.hi_open else '<='} {_g(self.hi)}" if self.hi is not None else ""
        return (" and ".join(b for b in (low, high) if b) or "finite") + unit


@record(frozen=True)
class Integer:
    """Decimal digits, in [lo, hi]; ``or_zero``: 0 also (meaning none)."""
    lo: int
    hi: int
    unit: str = ""
    or_zero: str = ""

    def parse(self, text: str) -> int:
        if not _INTEGER.match(text):
            _number(text)  # not a number at all says so
            raise Bad(f"must be an integer{' number of ' + self.unit if self.unit else ''}",
                      syntax=True)
        value = int(text)
        if not (self.lo <= value <= self.hi or (self.or_zero and value == 0)):
            raise Bad(f"must be {self.describe()}")
        return value

    def describe(self) -> str:
        span = (f"{self.lo} or {self.hi}" if self.hi == self.lo + 1 else
                f"between {self.lo} and {self.hi}") + (f" {self.unit}" if self.unit else "")
        return f"0 ({self.or_zero}) or {span}" if self.or_zero else span


@record(frozen=True)
class Choice:
    """One of ``options`` (``case``: case-sensitive); ``first_word``: only the first
    word is checked (module arguments may follow)."""
    options: Tuple[str, ...]
    case: bool = True
    first_word: bool = False

    def parse(self, text: str) -> str:
        word = text.split()[0] if self.first_word else text
        known = self.options if self.case else tuple(o.lower() for o in self.options)
        if (word if self.case else word.lower()) not in known:
            raise Bad(f"must be {self.describe()}")
        return word

    def describe(self) -> str:
        names = [repr(o) for o in self.options]
        return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


@record(frozen=True)
class Kinematics:
    """[KINS]KINEMATICS: the module's name and its arguments, each one deltakins acts
    on: rotarydeltakins has none (LinuxCNC's takes none either); deltakins takes
    ``conventions=rotarydelta`` (its default: LinuxCNC's frame and joint sign) or
    ``conventions=seed`` (deltakins' own)."""

    def parse(self, text: str) -> str:
        name, *args = text.split()
        if name not in ("rotarydeltakins", "deltakins"):
            raise Bad(f"must be {self.describe()}")
        for arg in args:
            if name == "deltakins" and arg in ("conventions=seed", "conventions=rotarydelta"):
                continue
            if name == "deltakins" and arg.startswith("conventions="):
                raise Bad(f"has {arg}: the conventions are rotarydelta (LinuxCNC's frame and "
                          "joint sign, the default) or seed (deltakins' own)")
            raise Bad(f"has the module argument {arg!r}, which deltakins does not know "
                      + ("(deltakins takes conventions=rotarydelta or conventions=seed)"
                         if name == "deltakins" else "(rotarydeltakins takes none)"))
        return name

    def describe(self) -> str:
        return "'rotarydeltakins' or 'deltakins'"


@record(frozen=True)
class Units:
    """LinuxCNC's machine units: a name with the given scale, or a number equal to it."""
    names: Tuple[str, ...]
    why: str

    def parse(self, text: str) -> str:
        if text.lower() in self.names:
            return text
        try:
            if float(text) == 1.0:
                return text
        except ValueError:
            pass
        raise Bad(f"must be {self.describe()}: {self.why}")

    def describe(self) -> str:
        return " or ".join(self.names) + " (or the number 1)"


#: [TRAJ]LINEAR_UNITS' names, as LinuxCNC reads them, and the unit each is
LINEAR_UNIT_NAMES = {"mm": "mm", "metric": "mm", "in": "in", "inch": "in", "imperial": "in"}


def linear_unit(text: str) -> str:
    """The machine's length unit, "mm" or "in", of a LINEAR_UNITS value: a name, or
    LinuxCNC's number of units per mm (1, or 1/25.4).  Raises Bad."""
    name = LINEAR_UNIT_NAMES.get(text.strip().lower())
    if name is not None:
        return name
    try:
        per_mm = float(text)
    except ValueError:
        per_mm = math.nan
    if per_mm == 1.0:
        return "mm"
    if abs(per_mm * 25.4 - 1.0) <= 1e-9:
        return "in"
    raise Bad("must be mm, metric, in, inch or imperial (or LinuxCNC's units per mm: 1 "
              "or 1/25.4): deltakins' machines are metric or inch")


@record(frozen=True)
class LinearUnits:
    """[TRAJ]LINEAR_UNITS: mm or inch, as LinuxCNC names them (see linear_unit)."""

    def parse(self, text: str) -> str:
        return linear_unit(text)

    def describe(self) -> str:
        return "mm, metric, in, inch or imperial"


@record(frozen=True)
class Coordinates:
    """LinuxCNC's [TRAJ]COORDINATES for a delta: the axes a program may name, X Y Z
    (the tool point) and the extra axes A (the tool's rotation), B C U V W (joints 4-8,
    passed through as rotarydeltakins passes them), each once, with or without
    spaces."""

    def parse(self, text: str) -> str:
        letters = [c for c in text.upper() if not c.isspace()]
        other = [c for c in letters if c not in "XYZABCUVW"]
        if other:
            raise Bad(f"names {other[0]!r}, no axis (LinuxCNC's are X Y Z A B C U V W)")
        if len(set(letters)) != len(letters):
            raise Bad("names an axis twice (a delta drives each axis by its kinematics once)")
        if not {"X", "Y", "Z"} <= set(letters):
            raise Bad("must name X, Y and Z (the tool point)")
        return "".join(letters)

    def describe(self) -> str:
        return "X Y Z and any of A B C U V W"


@record(frozen=True)
class Text:
    """Any non-empty text (a name, a path)."""

    def parse(self, text: str) -> str:
        return text

    def describe(self) -> str:
        return "any text, not empty"


@record(frozen=True)
class Folders:
    """A ':'-separated list of folders, as LinuxCNC's SUBROUTINE_PATH (an empty entry,
    '::', is skipped, as LinuxCNC's strtok skips it)."""
    most: int

    def parse(self, text: str) -> List[str]:
        parts = [p for p in text.split(":") if p]
        if any(p != p.strip() for p in parts):
            raise Bad("has spaces around a folder name (LinuxCNC: no whitespace in the list)")
        if len(parts) > self.most:
            raise Bad(f"names {len(parts)} folders: LinuxCNC searches at most {self.most}")
        return parts

    def describe(self) -> str:
        return f"folders separated by ':', at most {self.most}"


@record(frozen=True)
class Vector:
    """``n`` finite numbers, separated by spaces or commas, each within ``Real``."""
    n: int
    each: Real

    def parse(self, text: str) -> Tuple[float, ...]:
        words = text.replace(",", " ").split()
        if len(words) != self.n:
            raise Bad(f"must be {self.n} numbers ({self.each.unit}), not {len(words)}", syntax=True)
        out = []
        for w in words:
            try:
                out.append(self.each.parse(w))
            except Bad as exc:
                raise Bad(f"has {w!r}, which {exc}", exc.syntax) from None
        return tuple(out)

    def describe(self) -> str:
        return f"{self.n} numbers, each {self.each.describe()}"


# -- keys and sections ---------------------------------------------------------------------

@record(frozen=True)
class Key:
    """A key: its kind of value, what it means to the code that reads it, and why the
    rule is what it is (where it is not obvious).  ``many``: it may repeat, every
    occurrence counts."""
    kind: object
    meaning: str
    why: str = ""
    many: bool = False


class Values:
    """A section's checked values, for the rules across its keys."""

    def __init__(self, ini, section: str):
        self.ini, self.section = ini, section
        self.values: Dict[str, Tuple[object, int, str]] = {}  # key -> (value, line, text)

    def get(self, key: str):
        hit = self.values.get(key)
        return hit[0] if hit else None

    def fail(self, key: str, message: str) -> None:
        _, line, text = self.values[key]
        raise ConfigError(self.ini.path, line, f"[{self.section}]{key} = {_shown(text)} {message}")

    def line(self, key: str) -> int:
        return self.values[key][1]


Rule = Callable[[Values], None]


@record(frozen=True)
class Section:
    """The keys of a section (or of every section whose name matches), the rules
    across them, and whether other keys are refused (``closed``)."""
    keys: Dict[str, Key]
    rules: Sequence[Rule] = ()
    closed: bool = False
    meaning: str = ""


def _length(meaning: str, *, positive: bool = False, signed: bool = False, why: str = "") -> Key:
    lo = -MAX_LENGTH if signed else 0.0
    return Key(Real(lo, MAX_LENGTH, "mm", lo_open=positive), meaning, why)


def _angle(meaning: str, bound: float, *, open_: bool = False, why: str = "") -> Key:
    return Key(Real(-bound, bound, "deg", lo_open=open_, hi_open=open_), meaning, why)


def _rate(unit: str, meaning: str, *, zero_means: str = "") -> Key:
    """A positive rate; with ``zero_means``, 0 too (and what it means)."""
    return Key(Real(0.0, MAX_RATE, unit, lo_open=not zero_means), meaning, zero_means)


def _period(meaning: str, *, or_zero: str = "") -> Key:
    return Key(Integer(limits.MIN_THREAD_PERIOD_NS, limits.MAX_THREAD_PERIOD_NS, "ns", or_zero),
               meaning, "deltakins runs threads of 1 us to 1 s: limits.MIN_THREAD_PERIOD_NS, "
               "MAX_THREAD_PERIOD_NS")


def _timing(meaning: str) -> Key:
    return Key(Integer(0, limits.MAX_THREAD_PERIOD_NS, "ns"), meaning,
               "a u32 HAL parameter in ns; beyond a thread period it is no pulse timing")


# -- the rules across keys -------------------------------------------------------------------

def _less(low: str, high: str, *, equal: bool = False, what: str = "") -> Rule:
    """``low`` < ``high`` (``equal``: <=) where both are given; blamed on ``low``."""
    def rule(v: Values) -> None:
        a, b = v.get(low), v.get(high)
        if a is None or b is None:
            return
        if a > b or (a == b and not equal):
            v.fail(low, f"must be {'at most' if equal else 'below'} {high} = {_g(b)} "
                        f"(line {v.line(high)}){what}")
    return rule


def _home_within_limits(v: Values) -> None:
    home, lo, hi = v.get("HOME"), v.get("MIN_LIMIT"), v.get("MAX_LIMIT")
    if home is None:
        return
    if lo is not None and home < lo:
        v.fail("HOME", f"is below MIN_LIMIT = {_g(lo)} (line {v.line('MIN_LIMIT')}): a run "
                       "starts at HOME, which must be inside the joint's range")
    if hi is not None and home > hi:
        v.fail("HOME", f"is above MAX_LIMIT = {_g(hi)} (line {v.line('MAX_LIMIT')}): a run "
                       "starts at HOME, which must be inside the joint's range")


def _base_below_servo(v: Values) -> None:
    base, servo = v.get("BASE_PERIOD"), v.get("SERVO_PERIOD")
    if base and servo is not None and base > servo:
        v.fail("BASE_PERIOD", f"must be at most SERVO_PERIOD = {servo} (line "
                              f"{v.line('SERVO_PERIOD')}): the base thread is the fast one "
                              "(LinuxCNC's motmod: \"bad servo period\")")


_OBSTACLE_KEYS = {"box": ("MIN", "MAX"), "cylinder": ("CENTER", "RADIUS", "Z_MIN", "Z_MAX")}


def _obstacle_shape(v: Values) -> None:
    kind = v.get("TYPE")
    where = v.ini.section_lines.get(v.section)
    if kind is None:
        raise ConfigError(v.ini.path, where, f"[{v.section}] needs TYPE = box or cylinder")
    kind = kind.lower()
    other = "cylinder" if kind == "box" else "box"
    for key in _OBSTACLE_KEYS[other]:
        if key in v.values:
            v.fail(key, f"is a {other}'s key, and [{v.section}] is a {kind}")
    missing = [k for k in _OBSTACLE_KEYS[kind] if k not in v.values]
    if missing:
        raise ConfigError(v.ini.path, where, f"[{v.section}] (a {kind}) needs "
                          f"{', '.join(missing)}")
    if kind == "box":
        lo, hi = v.get("MIN"), v.get("MAX")
        above = [axis for axis, a, b in zip("xyz", lo, hi) if a > b]
        if above:
            v.fail("MIN", f"is above MAX = {' '.join(map(_g, hi))} (line {v.line('MAX')}) "
                          f"in {' and '.join(above)}")


# -- the table ----------------------------------------------------------------------------

KINS = Section({
    "KINEMATICS": Key(Kinematics(),
                      "the kinematics module: rotarydeltakins (LinuxCNC's frame and joint "
                      "sign: (x, y) = (y_seed, -x_seed), theta = -theta_seed), deltakins "
                      "(the same frame, and the exact model) or deltakins conventions=seed "
                      "(deltakins' own frame, the seed's)"),
    "JOINTS": Key(Integer(3, 9), "the joints: the three arms, then the extra axes A (the "
                  "tool's rotation, joint 3), B C (joints 4, 5, deg), U V W (joints 6-8, mm)",
                  "deltakins drives a rotary delta: 3 arms and up to 6 extra axes, as "
                  "LinuxCNC's 9"),
    "R": _length("base radius: the arms' pivots from the base centre"),
    "r": _length("platform radius: the forearms' joints from the platform centre"),
    "l1": _length("upper arm length", positive=True, why="an arm of no length is none"),
    "l2": _length("forearm (parallelogram) length", positive=True),
    "lE": _length("tool length below the platform (negative: above it)", signed=True),
    "SWING_LIMIT": Key(Real(0.0, 90.0, "deg", lo_open=True),
                       "the largest swing of a forearm out of its arm's plane (check)",
                       "a swing out of a plane is at most 90 deg; 0 would refuse every pose"),
    "ELBOW_MIN": _angle("the smallest elbow angle, upper arm to forearm (check)", 180.0),
    "ELBOW_MAX": _angle("the largest elbow angle (+-180: the arm stretched)", 180.0),
    "MIN_CONDITIONING": Key(Real(0.0, 1.0), "the least 1/cond(J) a pose may have "
                            "(check, workspace)", "1/cond(J) is in [0, 1]"),
    "LINK_RADIUS": _length("the arms' radius as segments, for collisions (check)"),
    "PARALLELOGRAM_WIDTH": _length("the virtual robot's distance between a forearm's two rods",
                                   positive=True),
}, rules=(_less("ELBOW_MIN", "ELBOW_MAX"),), meaning="the robot's kinematics")

#: [CHAIN_0]..[CHAIN_2], the exact model (Delta.from_ini): csrc/kins/dk_model.c's
#: params_valid, so that a value the model refuses is reported at its own line.
CHAIN = Section({
    "BASE_RADIUS": _length("the chain's base pivot from the base centre"),
    "BASE_ANGLE": _angle("the base pivot's angle about z", 720.0,
                         why="beyond two turns it is a typing error"),
    "BASE_HEIGHT": _length("the base pivot's height", signed=True),
    "AXIS_YAW": _angle("the pivot axis' error about z", 90.0, open_=True,
                       why="at 90 deg the axis lies along the arm: the arm cannot swing"),
    "AXIS_TILT": _angle("the pivot axis' tilt about the radial line", 90.0, open_=True,
                        why="at 90 deg the axis is vertical: the arm swings in a horizontal "
                            "plane, no delta"),
    "THETA_OFFSET": _angle("the joint's zero offset (true = commanded + offset)", 180.0),
    "L1": _length("the chain's upper arm length", positive=True),
    "L2": _length("the chain's forearm length", positive=True),
    "PLATFORM_RADIUS": _length("the chain's platform joint from the platform centre"),
    "PLATFORM_ANGLE": _angle("the platform joint's angle about z", 720.0),
    "PLATFORM_HEIGHT": _length("the platform joint's height in the platform frame", signed=True),
}, closed=True, meaning="one chain of the exact model")

EMCMOT = Section({
    "EMCMOT": Key(Choice(("motmod",), first_word=True), "the motion module the HAL files "
                  "load (loadrt [EMCMOT]EMCMOT)", "deltakins has LinuxCNC's motmod only"),
    "SERVO_PERIOD": _period("the servo thread's period: motion, the planner's sample time"),
    "BASE_PERIOD": _period("the base thread's period: software step generation",
                           or_zero="no base thread"),
}, rules=(_base_below_servo,), meaning="the motion controller")

TRAJ = Section({
    "COORDINATES": Key(Coordinates(), "the axes a program may name (another axis' word is "
                       "refused at its line, as LinuxCNC's interpreter refuses it)"),
    "MAX_LINEAR_VELOCITY": _rate("mm/s", "the tool's top speed (planner)"),
    "MAX_LINEAR_ACCELERATION": _rate("mm/s^2", "the tool's top acceleration (planner)"),
    "PLANNER_TYPE": Key(Integer(0, 1), "LinuxCNC's planner: 0 trapezoidal (acceleration-"
                        "limited), 1 S-curve (jerk-limited too)", "LinuxCNC's 2 is its "
                        "experimental 9D planner, which deltakins does not have"),
    "MAX_LINEAR_JERK": _rate("mm/s^3", "the tool's top jerk (PLANNER_TYPE = 1; LinuxCNC's "
                             "default 1e9)", zero_means="below 1: PLANNER_TYPE = 1 falls "
                             "back to the trapezoidal planner, as LinuxCNC's does"),
    "MAX_PROGRAM_TIME": Key(Real(0.0, MAX_SECONDS, "s", lo_open=True),
                            "seconds of motion a program may plan (limits.MAX_PROGRAM_TIME)",
                            "times in ns fit an int64"),
    "LINEAR_UNITS": Key(LinearUnits(), "LinuxCNC's machine length unit: the unit of every "
                        "length in the INI and the HAL (the geometry, the limits, the "
                        "speeds), of the trace and of a program until its G20 or G21"),
    "ANGULAR_UNITS": Key(Units(("deg", "degree"), "deltakins works in degrees"),
                         "LinuxCNC's machine angle unit"),
}, meaning="the trajectory planner")

_UNIT_NAMES = {"deg": "degree", "mm": "mm"}


def _joint(kind: str, u: str) -> Section:
    """A [JOINT_n] section: an angular joint (the arms, A B C: deg) or a linear one
    (U V W: mm)."""
    return Section({
        "TYPE": Key(Choice((kind,), case=False), "LinuxCNC's joint type",
                    "the arms and A B C turn (ANGULAR); U V W slide (LINEAR)"),
        "HOME": Key(Real(-MAX_ANGLE, MAX_ANGLE, u), "where the joint is when a run starts"),
        "MIN_LIMIT": Key(Real(unit=u), "the joint's lower soft limit (check, workspace)",
                         "any finite value: LinuxCNC's +-1e99 means none"),
        "MAX_LIMIT": Key(Real(unit=u), "the joint's upper soft limit"),
        "MAX_VELOCITY": _rate(f"{u}/s", "the joint's top speed (planner, check, stepdir)"),
        "MAX_ACCELERATION": _rate(f"{u}/s^2", "the joint's top acceleration (planner, check)"),
        "MAX_JERK": _rate(f"{u}/s^3", "the joint's top jerk ([TRAJ]PLANNER_TYPE = 1: planner, "
                          "check)", zero_means="0: none, as LinuxCNC's default"),
        "SCALE": Key(Real(-1e9, 1e9, f"steps/{u}", nonzero=True), f"steps per {u} "
                     "(stepgen, stepdriver): negative reverses the motor",
                     f"0 steps per {_UNIT_NAMES[u]} drives nothing"),
        "STEPGEN_MAXACCEL": _rate(f"{u}/s^2", "the step generator's acceleration limit",
                                  zero_means="0: none, as stepgen's maxaccel"),
        "FERROR": Key(Real(0.0, MAX_ANGLE, u, lo_open=True),
                      "the following error that aborts a run at MAX_VELOCITY (motion)"),
        "MIN_FERROR": Key(Real(0.0, MAX_ANGLE, u, lo_open=True),
                          "the following error that aborts a run at rest",
                          "LinuxCNC: never 0, a joint at rest would abort on any error"),
        "STEPLEN": _timing("step pulse high time (stepgen, parport reset-time)"),
        "STEPSPACE": _timing("step pulse low time"),
        "DIRSETUP": _timing("direction set-up before a step"),
        "DIRHOLD": _timing("direction hold after a step"),
        "MAX_TORQUE": _rate("N m", "the joint's torque, for the force polytope (workspace)"),
    }, rules=(_less("MIN_LIMIT", "MAX_LIMIT"), _home_within_limits,
              _less("MIN_FERROR", "FERROR", equal=True,
                    what=": the limit ramps from MIN_FERROR at rest up to FERROR")),
        meaning="one joint")


#: [JOINT_0]..[JOINT_5]: the three arms and the extra axes A B C (deg);
#: [JOINT_6]..[JOINT_8]: the extra axes U V W (mm).
JOINT = _joint("ANGULAR", "deg")
LINEAR_JOINT = _joint("LINEAR", "mm")

DISPLAY = Section({
    "SAMPLE_PERIOD": _period("the virtual robot's and the sampler's thread period"),
}, meaning="the virtual robot")

def _axis(u: str) -> Section:
    """An [AXIS_L] section: LinuxCNC's limits of one of the program's axes."""
    return Section({
        "MIN_LIMIT": Key(Real(unit=u), "the axis' lower soft limit: a move below it is "
                         "refused (check)", "any finite value: LinuxCNC's +-1e99 means none"),
        "MAX_LIMIT": Key(Real(unit=u), "the axis' upper soft limit"),
        "MAX_VELOCITY": _rate(f"{u}/s", "the axis' top speed (planner)"),
        "MAX_ACCELERATION": _rate(f"{u}/s^2", "the axis' top acceleration (planner)"),
        "MAX_JERK": _rate(f"{u}/s^3", "the axis' top jerk ([TRAJ]PLANNER_TYPE = 1: planner, "
                          "check)", zero_means="0: none, as LinuxCNC's default"),
    }, rules=(_less("MIN_LIMIT", "MAX_LIMIT"),), meaning="one of the program's axes")


#: [AXIS_X]..[AXIS_W]: x y z u v w in the machine's length unit, a b c in deg
AXIS_SECTIONS = {f"AXIS_{a}": _axis("deg" if a in "ABC" else "mm") for a in "XYZABCUVW"}

EMCIO = Section({
    "EMCIO": Key(Choice(("io",)), "LinuxCNC's io, loaded before the HAL files as its "
                 "launcher loads it (iocontrol's pins)", "deltakins has LinuxCNC's io"),
}, meaning="LinuxCNC's I/O controller")

HAL = Section({
    "HALFILE": Key(Text(), "a halcmd file the machine is wired by (run in order)", many=True),
    "HALUI": Key(Text(), "LinuxCNC's halui: not loaded (its GUI-side controls), said in "
                 "one line"),
    "POSTGUI_HALFILE": Key(Text(), "a halcmd file LinuxCNC runs once its GUI is up: not "
                           "run (its pins are the GUI's), said in one line", many=True),
    "SHUTDOWN": Key(Text(), "a halcmd file LinuxCNC runs as it shuts down: not run, said "
                    "in one line", many=True),
    "USER_TIMEOUT": Key(Real(0.0, limits.MAX_HAL_TIME, "s", lo_open=True),
                        "wall-clock seconds a user component may keep control "
                        "(limits.USER_TIMEOUT)", "no longer than a HAL session may run"),
}, meaning="the HAL")

RS274NGC = Section({
    "SUBROUTINE_PATH": Key(Folders(MAX_SUBROUTINE_DIRS), "folders searched for subroutine "
                           "files, after the program's (relative to the INI's folder)"),
    "MAX_EXECUTED_LINES": Key(Integer(1, 2**63 - 1), "G-code lines a program may execute "
                              "(limits.MAX_EXECUTED_LINES)", "a count that fits an int64"),
}, meaning="the G-code interpreter")

STEPDRIVER = Section({
    "MODEL": Key(Text(), "the stepper driver's name (a note)"),
    "MIN_HIGH": _timing("the driver's least STEP high time (stepdriver min-high)"),
    "MIN_LOW": _timing("the driver's least STEP low time"),
    "DIR_SETUP": _timing("the driver's least DIR set-up before STEP rises"),
    "DIR_HOLD": _timing("the driver's least DIR hold after STEP rises"),
}, meaning="the stepper drivers behind the parallel port")

_COORDINATE = Real(-MAX_LENGTH, MAX_LENGTH, "mm")
OBSTACLE = Section({
    "TYPE": Key(Choice(("box", "cylinder"), case=False), "the obstacle's shape"),
    "MIN": Key(Vector(3, _COORDINATE), "a box's lowest corner x y z"),
    "MAX": Key(Vector(3, _COORDINATE), "a box's highest corner x y z"),
    "CENTER": Key(Vector(2, _COORDINATE), "an upright cylinder's axis x y"),
    "RADIUS": _length("an upright cylinder's radius", positive=True),
    "Z_MIN": Key(_COORDINATE, "the cylinder's bottom"),
    "Z_MAX": Key(_COORDINATE, "the cylinder's top"),
}, rules=(_obstacle_shape, _less("Z_MIN", "Z_MAX")), closed=True,
    meaning="an obstacle the arms must not touch (check, the virtual robot)")

#: Section name -> its keys.  Patterns: JOINT_0..8, CHAIN_0..2, every OBSTACLE... (as
#: check.obstacles_from_ini takes them).
SECTIONS: Dict[str, Section] = {
    "KINS": KINS, "EMCMOT": EMCMOT, "TRAJ": TRAJ, "DISPLAY": DISPLAY, "HAL": HAL,
    "RS274NGC": RS274NGC, "STEPDRIVER": STEPDRIVER, "EMCIO": EMCIO, **AXIS_SECTIONS,
    **{f"JOINT_{j}": JOINT for j in range(6)},
    **{f"JOINT_{j}": LINEAR_JOINT for j in range(6, 9)},
    **{f"CHAIN_{i}": CHAIN for i in range(3)},
}
_CHAIN_LIKE = re.compile(r"CHAIN_\d+\Z")


def section_of(name: str) -> Optional[Section]:
    """The table's entry for a section name, or None (not one deltakins reads)."""
    if name in SECTIONS:
        return SECTIONS[name]
    if name.startswith("OBSTACLE"):
        return OBSTACLE
    return None


# -- validation -----------------------------------------------------------------------------

def _shown(text: str) -> str:
    """A value as the message shows it: as typed, unless it has odd characters or is long."""
    if len(text) > 60:
        return repr(text[:57]) + "..."
    if not text.isprintable() or text != text.strip() or not text:
        return repr(text)
    return text


def _check_section(ini, name: str, section: Section) -> None:
    found = Values(ini, name)
    for key, text, line in ini.sections[name]:
        spec = section.keys.get(key)
        if spec is None:
            if section.closed:
                raise ConfigError(ini.path, line, f"[{name}] unknown key {key!r} (known: "
                                  f"{', '.join(section.keys)})")
            continue
        if key in found.values and not spec.many:
            raise ConfigError(ini.path, line, f"[{name}]{key} is given again (first at line "
                              f"{found.line(key)}, which is the one LinuxCNC reads): "
                              "keep one")
        if not text:
            raise ConfigError(ini.path, line, f"[{name}]{key} has no value ({spec.meaning})")
        try:
            value = spec.kind.parse(text)
        except Bad as exc:
            why = f" ({spec.why})" if spec.why and not exc.syntax else ""
            raise ConfigError(ini.path, line, f"[{name}]{key} = {_shown(text)} {exc}{why}") from None
        if key not in found.values:
            found.values[key] = (value, line, text)
    for rule in section.rules:
        rule(found)


def validate(ini):
    """Check every key of ``ini`` the table lists (see the module doc); returns ``ini``.
    Raises ConfigError at the first broken rule, in file order."""
    for name in ini.sections:
        if _CHAIN_LIKE.match(name) and name not in SECTIONS:
            raise ConfigError(ini.path, ini.section_lines.get(name),
                              f"[{name}]: the robot's chains are [CHAIN_0], [CHAIN_1] and "
                              "[CHAIN_2]")
    for name in sorted(ini.sections, key=lambda s: ini.section_lines.get(s, 0)):
        section = section_of(name)
        if section is not None:
            _check_section(ini, name, section)
    return ini


def describe() -> List[str]:
    """The table as text, one line per key: ``[SECTION]KEY: rule; meaning``."""
    out = []
    seen = set()
    names = list(SECTIONS) + ["OBSTACLE_n"]
    for name in names:
        section = section_of(name)
        shown = re.sub(r"\AAXIS_[A-Z]\Z", "AXIS_L", re.sub(r"_\d+\Z", "_n", name))
        if shown in seen:
            continue
        seen.add(shown)
        for key, spec in section.keys.items():
            rule = spec.kind.describe()
            out.append(f"[{shown}]{key}: {rule}; {spec.meaning}")
    return out
