"""Stepper drivers behind the emulated parallel port: what turns the port's step/dir
lines into motor angles (csrc/hal/components/dk_driver.c).

``loadrt stepdriver count=3 port=0`` puts three drivers behind ``parport.0``.  Each
(``stepdriver.N``) reads the two connector pins it is wired to (``step-pin``,
``dir-pin``) at every change of the port's lines, with the change's exact time,
counts a (micro)step on each rising edge of step, and checks the driver's timing
limits (``min-high``, ``min-low``, ``dir-setup``, ``dir-hold`` in ns; the DRV8825's
1.9 µs high and low, 650 ns set-up and hold by default): an edge that breaks one is
counted (``short-high``, ``short-low``, ``setup-violations``, ``hold-violations``,
their sum on the ``violations`` pin), a step that real hardware might miss or take
the wrong way.  ``position-fb`` = counts / ``scale`` (steps per unit, after gearing)
is the motor's angle: wired to ``joint.N.motor-pos-fb`` it closes the loop through
the motors rather than through the stepgen's own count.  LinuxCNC has no such
component (its drivers are hardware); the names follow its habits.
"""
from __future__ import annotations

from typing import Dict, List

from ..._hal import ffi, lib
from ...hal.core import BIT, FLOAT, OUT, RO, RW, S32, U32, Component, Hal, HalError, c_integer

_PINS = (("counts", S32), ("position-fb", FLOAT), ("violations", S32))
_SETTINGS = (("step-pin", U32, "step_pin"), ("dir-pin", U32, "dir_pin"),
             ("dir-invert", BIT, "dir_invert"), ("scale", FLOAT, "scale"),
             ("min-high", U32, "min_high"), ("min-low", U32, "min_low"),
             ("dir-setup", U32, "dir_setup"), ("dir-hold", U32, "dir_hold"))
_COUNTERS = (("short-high", S32, "short_high"), ("short-low", S32, "short_low"),
             ("setup-violations", S32, "setup_violations"),
             ("hold-violations", S32, "hold_violations"), ("peak-rate", FLOAT, "peak_rate"))


class StepDrivers:
    """The drivers behind one port: the C bank the port calls at every line change."""

    def __init__(self, hal: Hal, n: int, port):
        self.comp = Component(hal, "stepdriver")
        self.n, self.port = n, port
        self.drivers = ffi.new("dk_driver[]", n)
        self.cpins = ffi.new("dk_driver_pins[]", n)
        self.bank = ffi.new("dk_driver_bank *", {"n_drivers": n, "drivers": self.drivers,
                                                 "pins": self.cpins})
        self.pins: List[Dict[str, object]] = []
        for i in range(n):
            lib.dk_driver_init(self.drivers + i)
            d, slots = self.drivers + i, self.cpins + i
            self.pins.append({name: self.comp.newpin(f"{i}.{name}", kind, OUT,
                                                     ffi.addressof(slots, name.replace("-", "_")))
                              for name, kind in _PINS})
            for name, kind, field in _SETTINGS:
                self.comp.newparam(f"{i}.{name}", kind, RW, ffi.addressof(d, field))
            for name, kind, field in _COUNTERS:
                self.comp.newparam(f"{i}.{name}", kind, RO, ffi.addressof(d, field))
        # on_change works the lines' bits out again after a setp of step-pin or dir-pin
        self.comp.changed = self._replan
        c = port.regs.port
        if c.on_change != ffi.NULL:
            raise HalError(f"stepdriver: {port.pre} already has drivers behind it")
        c.on_change = ffi.addressof(lib, "dk_driver_on_change")
        c.on_change_arg = self.bank
        self.comp.ready()

    def _replan(self) -> None:
        self.bank.planned = False

    def summary(self, i: int) -> Dict[str, object]:
        d = self.drivers[i]
        return {"counts": int(d.count), "peak_rate": float(d.peak_rate),
                "short_high": d.short_high, "short_low": d.short_low,
                "setup": d.setup_violations, "hold": d.hold_violations,
                "violations": d.short_high + d.short_low + d.setup_violations + d.hold_violations,
                "position": float(self.pins[i]["position-fb"].value)}


def load(hal: Hal, options: Dict[str, str]) -> StepDrivers:
    """``loadrt stepdriver count=N [port=K]`` (after ``loadrt hal_parport``)."""
    unknown = set(options) - {"count", "port"}
    if unknown:
        raise HalError(f"stepdriver: unknown module argument '{sorted(unknown)[0]}'")
    try:
        n, k = c_integer(options.get("count", "1")), c_integer(options.get("port", "0"))
    except ValueError:
        raise HalError("stepdriver: count= and port= are numbers") from None
    if not 1 <= n <= 16:
        raise HalError(f"stepdriver: count={n}, 1 to 16 drivers")
    ports = getattr(hal, "parports", [])
    if not 0 <= k < len(ports):
        raise HalError(f"stepdriver: no parport.{k} (loadrt hal_parport first)")
    if "stepdriver" in hal.components:
        raise HalError("stepdriver: module already loaded")
    drivers = StepDrivers(hal, n, ports[k])
    hal.stepdrivers = drivers  # type: ignore[attr-defined]
    return drivers
