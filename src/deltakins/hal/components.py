"""LinuxCNC's common HAL components, with its names, pins and behaviour: and2, or2, not,
xor2 (in C: a servo thread with a gate in it runs all in C), mux2, sum2, scale, lowpass,
ddt, limit1, limit3, siggen, timedelta; and deltakins' own partsensor (a part sensor on
a conveyor, in simulated time: see _partsensor).

``loadrt NAME count=N`` makes NAME.0 .. NAME.N-1, ``names=a,b`` makes a and b; each
instance exports one function named like the instance (``addf and2.0 servo-thread``).
"""
from __future__ import annotations

import math
from typing import Callable, Dict, NamedTuple, Union

from .._hal import ffi, lib
from ..targets.stepper import parport, stepdriver
from . import kins, sampler, stepgen
from .core import BIT, FLOAT, IN, OUT, RW, S32, U32, Component, Hal, HalError, show_number


def _pins(c: Component, spec):
    for name, kind, direction in spec:
        c.newpin(name, kind, direction)


# (NamedTuple's call form: its class form compiles each string annotation at start-up)
CFunction = NamedTuple("CFunction", [("funct", str), ("arg", object)])
CFunction.__doc__ = """A maker's C function: a dk_hal_funct of the library on its struct ``arg``
    (which the component keeps alive)."""


def _gate(c: Component, op: int, inputs) -> CFunction:
    """A logic gate in C (csrc/hal/components/dk_logic.c), so that a servo thread with
    one in it still runs all in C."""
    g = ffi.new("dk_logic *")
    g.op = op
    for name, field in zip(inputs, ("in0", "in1")):
        c.newpin(name, BIT, IN, ffi.addressof(g, field))
    c.newpin("out", BIT, OUT, ffi.addressof(g, "out"))
    return CFunction("dk_logic_funct", g)


def _and2(c: Component):
    return _gate(c, lib.DK_LOGIC_AND2, ("in0", "in1"))


def _or2(c: Component):
    return _gate(c, lib.DK_LOGIC_OR2, ("in0", "in1"))


def _xor2(c: Component):
    return _gate(c, lib.DK_LOGIC_XOR2, ("in0", "in1"))


def _not(c: Component):
    return _gate(c, lib.DK_LOGIC_NOT, ("in",))


def _partsensor(c: Component):
    """A part sensor on a conveyor (deltakins', not LinuxCNC's; csrc/hal/components/dk_logic.c): pins
    ``out`` (a part is there), ``pick`` (in: a rising edge takes the part away: wire
    the gripper to it), ``enable`` (in, TRUE: the conveyor runs), ``parts``,
    ``picked``, ``missed`` (s32 counts); parameters ``first`` (s of HAL time: the
    first part), ``interval`` (s between two parts; 0: one part only), ``hold`` (s a
    part stays unpicked before it goes by; 0: until picked), ``max-parts`` (0: no
    limit)."""
    p = ffi.new("dk_partsensor *")
    for name, field, kind, d in (("out", "out", BIT, OUT), ("pick", "pick", BIT, IN),
                                 ("enable", "enable", BIT, IN), ("parts", "parts", S32, OUT),
                                 ("picked", "picked", S32, OUT), ("missed", "missed", S32, OUT)):
        c.newpin(name, kind, d, ffi.addressof(p, field))
    c.pins["enable"].value = True
    for name, field, kind in (("first", "first", FLOAT), ("interval", "interval", FLOAT),
                              ("hold", "hold", FLOAT), ("max-parts", "max_parts", S32)):
        c.newparam(name, kind, RW, ffi.addressof(p, field))
    reported = []

    def faults():
        if p.fault and not reported:
            reported.append(c.hal.time_ns)
        if not reported:
            return []
        return [(reported[0], f"{c.prefix}: first {p.first!r}, interval {p.interval!r}, hold "
                              f"{p.hold!r} s, max-parts {p.max_parts}: times are finite and "
                              ">= 0, max-parts >= 0; no part came or went meanwhile")]
    c.hal.add_fault_source(faults)
    return CFunction("dk_partsensor_funct", p)


def _mux2(c: Component):
    _pins(c, [("sel", BIT, IN), ("out", FLOAT, OUT), ("in0", FLOAT, IN), ("in1", FLOAT, IN)])
    p = c.pins
    def run(period):
        p["out"].value = p["in1"].value if p["sel"].value else p["in0"].value
    return run


def _sum2(c: Component):
    _pins(c, [("in0", FLOAT, IN), ("in1", FLOAT, IN), ("out", FLOAT, OUT)])
    for name, default in (("gain0", 1.0), ("gain1", 1.0), ("offset", 0.0)):
        c.newparam(name, FLOAT, RW).value = default
    p, q = c.pins, c.params
    def run(period):
        p["out"].value = (p["in0"].value * q["gain0"].value + p["in1"].value * q["gain1"].value
                          + q["offset"].value)
    return run


def _scale(c: Component):
    _pins(c, [("in", FLOAT, IN), ("gain", FLOAT, IN), ("offset", FLOAT, IN), ("out", FLOAT, OUT)])
    p = c.pins  # (LinuxCNC's gain starts at 0, as halrun shows)
    def run(period):
        p["out"].value = p["in"].value * p["gain"].value + p["offset"].value
    return run


def _lowpass(c: Component):
    _pins(c, [("in", FLOAT, IN), ("out", FLOAT, OUT), ("load", BIT, IN)])
    gain = c.newparam("gain", FLOAT, RW)
    p = c.pins
    def run(period):
        if p["load"].value:
            p["out"].value = p["in"].value
        else:
            out = p["out"].value
            p["out"].value = out + (p["in"].value - out) * gain.value
    return run


def _ddt(c: Component):
    _pins(c, [("in", FLOAT, IN), ("out", FLOAT, OUT)])
    p = c.pins
    state = {"old": 0.0}
    def run(period):
        x = p["in"].value
        p["out"].value = (x - state["old"]) / (period * 1e-9)
        state["old"] = x
    return run


def _limit1(c: Component):
    _pins(c, [("in", FLOAT, IN), ("out", FLOAT, OUT), ("min", FLOAT, IN), ("max", FLOAT, IN)])
    c.pins["min"].value, c.pins["max"].value = -1e20, 1e20
    p = c.pins
    def run(period):
        p["out"].value = min(max(p["in"].value, p["min"].value), p["max"].value)
    return run


def _limit3(c: Component):
    """Position, velocity and acceleration limits: LinuxCNC's limit3 moves out towards
    in with a trapezoidal velocity profile (the stopping-distance rule)."""
    _pins(c, [("in", FLOAT, IN), ("out", FLOAT, OUT), ("min", FLOAT, IN), ("max", FLOAT, IN),
              ("maxv", FLOAT, IN), ("maxa", FLOAT, IN), ("enable", BIT, IN), ("load", BIT, IN),
              ("smooth-steps", U32, IN)])
    for name in ("min", "max", "maxv", "maxa"):
        c.pins[name].value = -1e20 if name == "min" else 1e20
    c.pins["enable"].value = True
    c.pins["smooth-steps"].value = 2
    p = c.pins
    st = {"v": 0.0, "first": True}
    def run(period):
        dt = period * 1e-9
        if p["load"].value or not p["enable"].value:
            p["out"].value = p["in"].value if p["load"].value else p["out"].value
            st["v"] = 0.0
            return
        target = min(max(p["in"].value, p["min"].value), p["max"].value)
        out = p["out"].value
        if st["first"]:
            st["first"] = False
        maxv, maxa = abs(p["maxv"].value), abs(p["maxa"].value)
        v = st["v"]
        err = target - out
        # the speed from which we can still stop at the target
        stop_v = math.sqrt(2 * maxa * abs(err)) if maxa > 0 else maxv
        want = math.copysign(min(maxv, stop_v, abs(err) / dt), err)
        dv = max(-maxa * dt, min(maxa * dt, want - v))
        v += dv
        out += v * dt
        if (err > 0 and out > target) or (err < 0 and out < target):
            out, v = target, 0.0
        st["v"] = v
        p["out"].value = out
    return run


def _siggen(c: Component):
    _pins(c, [("square", FLOAT, OUT), ("sawtooth", FLOAT, OUT), ("triangle", FLOAT, OUT),
              ("sine", FLOAT, OUT), ("cosine", FLOAT, OUT), ("clock", BIT, OUT),
              ("frequency", FLOAT, IN), ("amplitude", FLOAT, IN), ("offset", FLOAT, IN),
              ("reset", BIT, IN)])
    c.pins["frequency"].value, c.pins["amplitude"].value = 1.0, 1.0
    p = c.pins
    st = {"index": 0.0}
    def run(period):
        if p["reset"].value:
            st["index"] = 0.0
        else:
            step = p["frequency"].value * period * 1e-9
            if not math.isfinite(step):  # no phase to go on from: hold, and say so
                if not st.get("faulted"):
                    st["faulted"] = True
                    c.hal.fault(f"{c.prefix}.frequency is {show_number(p['frequency'].value)} "
                                f"at t = {c.hal.time_ns * 1e-9:.3f} s")
                return
            st["index"] += step
            st["index"] -= math.floor(st["index"])
        i = st["index"]
        a, o = p["amplitude"].value, p["offset"].value
        p["sawtooth"].value = (2.0 * i - 1.0) * a + o
        # as LinuxCNC's: the first half-cycle low (square -1, clock FALSE), the triangle
        # falling from +1 through it and rising back in the second
        p["square"].value = (-1.0 if i < 0.5 else 1.0) * a + o
        p["clock"].value = i >= 0.5
        tri = 1.0 - 4.0 * i if i < 0.5 else 4.0 * i - 3.0
        p["triangle"].value = tri * a + o
        p["sine"].value = math.sin(2 * math.pi * i) * a + o
        p["cosine"].value = math.cos(2 * math.pi * i) * a + o
    return run


def _timedelta(c: Component):
    """Measures the time between calls: here, in simulated time, exactly the period."""
    _pins(c, [("out", S32, OUT), ("err", S32, OUT), ("min", S32, OUT), ("max", S32, OUT),
              ("jitter", S32, OUT), ("avg-err", FLOAT, OUT), ("reset", BIT, IN),
              ("current-error", S32, OUT), ("current-jitter", S32, OUT)])
    p = c.pins
    st = {"count": 0, "sum": 0.0, "last": None, "t": 0}
    def run(period):
        st["t"] += period
        if p["reset"].value or st["last"] is None:
            st.update(count=0, sum=0.0, last=st["t"])
            p["min"].value, p["max"].value, p["jitter"].value = 0, 0, 0
            return
        d = st["t"] - st["last"]
        st["last"] = st["t"]
        p["out"].value = d
        err = d - period
        p["err"].value = err
        st["count"] += 1
        st["sum"] += err
        p["min"].value = d if st["count"] == 1 else min(p["min"].value, d)
        p["max"].value = d if st["count"] == 1 else max(p["max"].value, d)
        p["jitter"].value = max(abs(p["max"].value - period), abs(period - p["min"].value))
        p["avg-err"].value = st["sum"] / st["count"]
    return run


MAKERS: Dict[str, Callable[[Component], Union[Callable[[int], None], CFunction]]] = {
    "and2": _and2, "or2": _or2, "xor2": _xor2, "not": _not, "mux2": _mux2, "sum2": _sum2,
    "scale": _scale, "lowpass": _lowpass, "ddt": _ddt, "limit1": _limit1, "limit3": _limit3,
    "siggen": _siggen, "timedelta": _timedelta,
}
# deltakins' own components (not LinuxCNC's), loaded the same way
OWN: Dict[str, Callable[[Component], CFunction]] = {"partsensor": _partsensor}


# the function's name after the instance's, where it is not the instance's own name
FUNCTION = {"siggen": "update"}


# modules made from their own arguments, not count=/names=: name -> load(hal, options)
OPTION_MODULES: Dict[str, Callable[[Hal, Dict[str, str]], object]] = {
    "stepgen": stepgen.load,
    "hal_parport": lambda hal, options: parport.load(hal, options),
    "stepdriver": stepdriver.load,
    "sampler": sampler.load,
    "rotarydeltakins": kins.load_rotarydeltakins,
    "deltakins": kins.load_deltakins,
}


def load(hal: Hal, module: str, count: int = 1, names=None, extra=None, options=None) -> None:
    """``loadrt module count=N`` / ``names=a,b``; ``extra``: modules the runner
    provides (motmod), name -> factory(hal); ``options``: the other module arguments,
    for modules that take their own (stepgen's step_type).  A module that fails is
    not loaded at all (what it had made is removed), as LinuxCNC's."""
    mark = hal.mark()
    try:
        _load(hal, module, count, names, extra, options)
    except BaseException:
        hal.undo(mark)
        raise


def _load(hal: Hal, module: str, count: int, names, extra, options) -> None:
    if extra and module in extra:
        # the runner's module (motmod) reads its arguments from the HAL as it is made
        hal.module_options = dict(options or {})
        try:
            extra[module](hal)
        finally:
            hal.module_options = None
        return
    if module in OPTION_MODULES:
        OPTION_MODULES[module](hal, dict(options or {}))
        return
    maker = MAKERS.get(module) or OWN.get(module)
    if maker is None:
        raise HalError(f"loadrt: module '{module}' not found")
    n = len(names) if names else count
    if n < 1:
        raise HalError(f"{module}: count={n}: at least 1 instance")
    hal.make_room(n * _instance_size(module))  # before making any: count=1000000000
    instances = list(names) if names else [f"{module}.{i}" for i in range(count)]
    for name in instances:
        comp = Component(hal, name)
        run = maker(comp)
        if isinstance(run, CFunction):
            comp.c_state = run.arg  # alive while C reads it
            comp.export_c(FUNCTION.get(module, ""), run.funct, run.arg)
        else:
            comp.export(FUNCTION.get(module, ""), run)
        comp.ready()


_SIZES: Dict[str, int] = {}


def _instance_size(module: str) -> int:
    """The pins and parameters of one instance of a MAKERS (or OWN) module."""
    if module not in _SIZES:
        scratch = Hal()
        (MAKERS.get(module) or OWN[module])(Component(scratch, "x"))
        _SIZES[module] = len(scratch.pins) + len(scratch.params)
    return max(_SIZES[module], 1)
