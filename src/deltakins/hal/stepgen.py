"""LinuxCNC's ``stepgen`` HAL component: software step/dir generation (step type 0) in
position mode, on the C core of csrc/dk_stepgen.c.

``loadrt stepgen step_type=0,0,0`` makes channels stepgen.0 .. stepgen.2 in one
component, with LinuxCNC 2.9's pins and parameters (names, types, directions,
defaults) and its three functions for all channels: ``stepgen.make-pulses`` (base
thread), ``stepgen.update-freq`` and ``stepgen.capture-position`` (servo thread).
Timing parameters are in ns and are rounded up to whole base periods by update-freq;
a maxvel above the step-rate ceiling 1/(steplen+stepspace) is clamped, not refused,
as LinuxCNC does.
"""
from __future__ import annotations

import math
from typing import Dict, List

from .._kinematics import ffi, lib
from .core import BIT, FLOAT, IN, OUT, RO, RW, S32, U32, Component, Hal, HalError

_PINS = (("counts", S32, OUT), ("dir", BIT, OUT), ("enable", BIT, IN),
         ("position-cmd", FLOAT, IN), ("position-fb", FLOAT, OUT), ("step", BIT, OUT))
# HAL parameter -> field of dk_stepgen_params (the ones update-freq may rewrite)
_TUNABLE = {"position-scale": "position_scale", "maxvel": "maxvel", "maxaccel": "maxaccel",
            "steplen": "steplen", "stepspace": "stepspace", "dirsetup": "dirsetup",
            "dirhold": "dirhold"}
_PARAM_TYPES = {"position-scale": FLOAT, "maxvel": FLOAT, "maxaccel": FLOAT, "steplen": U32,
                "stepspace": U32, "dirsetup": U32, "dirhold": U32}
MAX_CHANNELS = 16  # LinuxCNC's MAX_CHAN


def parse_options(options: Dict[str, str]) -> List[int]:
    """The step type of each channel from ``step_type=0,0`` (and ``ctrl_type``)."""
    unknown = set(options) - {"step_type", "ctrl_type"}
    if unknown:
        raise HalError(f"stepgen: unknown module argument '{sorted(unknown)[0]}'")
    text = options.get("step_type", "")
    if not text:
        raise HalError("STEPGEN: ERROR: no channels configured")
    try:
        types = [int(t, 0) for t in text.split(",")]
    except ValueError:
        raise HalError(f"STEPGEN: ERROR: bad step_type '{text}'") from None
    if len(types) > MAX_CHANNELS:
        raise HalError(f"STEPGEN: ERROR: at most {MAX_CHANNELS} channels")
    for n, t in enumerate(types):
        if t != 0:
            raise HalError(f"stepgen: step type {t} for channel {n} is not supported "
                           "(only step_type=0, step/dir)")
    ctrl = options.get("ctrl_type", "")
    for n, c in enumerate(ctrl.split(",") if ctrl else []):
        if c not in ("", "p", "P"):
            raise HalError(f"stepgen: ctrl_type '{c}' for channel {n} is not supported "
                           "(only position mode, 'p')")
    return types


class Stepgen:
    """All channels of one ``loadrt stepgen``: the C state, with the HAL's pins and
    parameters in it (pins as pointers, parameters as the struct's fields: what
    update-freq rounds or clamps is what getp shows)."""

    def __init__(self, hal: Hal, n: int):
        self.comp = Component(hal, "stepgen")
        self.n = n
        self.chans = ffi.new("dk_stepgen[]", n)
        self.cparams = ffi.new("dk_stepgen_params[]", n)
        self.cpins = ffi.new("dk_stepgen_pins[]", n)
        self.state = ffi.new("dk_stepgen_hal *", {"n_channels": n, "channels": self.chans,
                                                  "params": self.cparams, "pins": self.cpins})
        for i in range(n):
            if lib.dk_stepgen_init(self.chans + i, self.cparams + i) < 0:
                raise HalError(f"stepgen: cannot initialise channel {i}")
        self.pins = [self._pins(i) for i in range(n)]
        self.params = [self._params(i) for i in range(n)]
        c = self.comp
        c.export_c("make-pulses", "dk_stepgen_make_pulses_funct", self.state)
        c.export_c("update-freq", "dk_stepgen_update_freq_funct", self.state,
                   explain=self._why_not_followed)
        c.export_c("capture-position", "dk_stepgen_capture_position_funct", self.state)
        c.ready()

    def _pins(self, i: int) -> dict:
        slots = self.cpins + i
        return {name: self.comp.newpin(f"{i}.{name}", kind, d,
                                       ffi.addressof(slots, name.replace("-", "_")))
                for name, kind, d in _PINS}

    def _params(self, i: int) -> dict:
        chan, params = self.chans + i, self.cparams + i
        out = {"frequency": self.comp.newparam(f"{i}.frequency", FLOAT, RO,
                                               ffi.addressof(chan, "freq")),
               "rawcounts": self.comp.newparam(f"{i}.rawcounts", S32, RO,
                                               ffi.addressof(chan, "rawcount"))}
        for name, field in _TUNABLE.items():  # the C defaults are LinuxCNC's
            out[name] = self.comp.newparam(f"{i}.{name}", _PARAM_TYPES[name], RW,
                                           ffi.addressof(params, field))
        return out

    def _why_not_followed(self, status: int) -> str:
        for p in self.pins:
            cmd = p["position-cmd"].value
            if not math.isfinite(cmd):
                return f"{p['position-cmd'].name} is {cmd!r}: no steps for a command that is not finite"
        return f"failed with status {status}"


def load(hal: Hal, options: Dict[str, str]) -> Stepgen:
    """``loadrt stepgen step_type=...``."""
    if "stepgen" in hal.components:
        raise HalError("stepgen: module already loaded")
    return Stepgen(hal, len(parse_options(options)))
