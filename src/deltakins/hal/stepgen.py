"""LinuxCNC's ``stepgen`` HAL component: software step generation in position mode,
step types 0 (step/dir), 1 (up/down) and 2 (quadrature), on the C core of
csrc/hal/components/dk_stepgen.c.

``loadrt stepgen step_type=0,1,2`` makes channels stepgen.0 .. stepgen.2 in one
component, with LinuxCNC 2.9's pins and parameters for each channel's type (names,
types, directions, defaults) and its three functions for all channels:
``stepgen.make-pulses`` (base thread), ``stepgen.update-freq`` and
``stepgen.capture-position`` (servo thread).  The output pins are step/dir (type 0),
up/down (type 1) or phase-A/phase-B (type 2); the timing parameters steplen,
stepspace, dirsetup, dirhold (type 0), steplen, stepspace, dirdelay (type 1) or
steplen, dirdelay (type 2).  They are in ns and are rounded up to whole base periods
by update-freq; a maxvel above the step-rate ceiling 1/(steplen+stepspace) (type 2:
1/steplen) is clamped, not refused, as LinuxCNC does.

Faults (where LinuxCNC's stepgen would step on a NaN): a position-cmd, position-scale,
maxvel or maxaccel that is not finite, or a position-scale of about 0 (which LinuxCNC
replaces by 1 without a word), stops every channel of the stepgen where it is, for
good: no more steps.  :meth:`Hal.faults` says which channel, what value and when
(``stepgen.0.position-cmd is nan at t = 1.234 s``).
"""
from __future__ import annotations

from typing import Dict, List, Tuple

from .._hal import ffi, lib
from .core import BIT, FLOAT, IN, OUT, RO, RW, S32, U32, Component, Hal, HalError, c_integer, show_number

_PINS = (("counts", S32, OUT), ("enable", BIT, IN), ("position-cmd", FLOAT, IN),
         ("position-fb", FLOAT, OUT))
# per step type: the HAL names of its two output pins, dk_stepgen_pins' 'step' and
# 'dir' (LinuxCNC's phase[0] and phase[1])
_OUTPUTS = {0: ("step", "dir"), 1: ("up", "down"), 2: ("phase-A", "phase-B")}
# HAL parameter -> field of dk_stepgen_params (the ones update-freq may rewrite), per
# step type: types 1 and 2 call dirhold 'dirdelay' and have no dirsetup, type 2 no
# stepspace either (their fields are held at 0)
_COMMON = {"position-scale": "position_scale", "maxvel": "maxvel", "maxaccel": "maxaccel",
           "steplen": "steplen"}
_TUNABLE = {0: dict(_COMMON, stepspace="stepspace", dirsetup="dirsetup", dirhold="dirhold"),
            1: dict(_COMMON, stepspace="stepspace", dirdelay="dirhold"),
            2: dict(_COMMON, dirdelay="dirhold")}
_FLOATS = {"position-scale", "maxvel", "maxaccel"}  # the others are u32 (ns)
STEP_TYPES = {0: "step/dir", 1: "up/down", 2: "quadrature"}
MAX_CHANNELS = 16  # LinuxCNC's MAX_CHAN
MAX_STEP_TYPE = 15  # LinuxCNC's: 3..14 phase patterns, 15 user_step_type


def parse_options(options: Dict[str, str]) -> List[int]:
    """The step type of each channel from ``step_type=0,0`` (and ``ctrl_type``)."""
    unknown = set(options) - {"step_type", "ctrl_type"}
    if unknown:
        raise HalError(f"stepgen: unknown module argument '{sorted(unknown)[0]}'")
    text = options.get("step_type", "")
    if not text:
        raise HalError("STEPGEN: ERROR: no channels configured")
    try:
        types = [c_integer(t) for t in text.split(",")]
    except ValueError:
        raise HalError(f"STEPGEN: ERROR: bad step_type '{text}'") from None
    if len(types) > MAX_CHANNELS:
        raise HalError(f"STEPGEN: ERROR: at most {MAX_CHANNELS} channels")
    if -1 in types:  # LinuxCNC's end of the list
        types = types[:types.index(-1)]
        if not types:
            raise HalError("STEPGEN: ERROR: no channels configured")
    for n, t in enumerate(types):
        if not 0 <= t <= MAX_STEP_TYPE:
            raise HalError(f"STEPGEN: ERROR: bad stepping type '{t}', axis {n}")
        if t not in STEP_TYPES:
            raise HalError(f"stepgen: step type {t} for channel {n} is not supported "
                           "(only step_type 0 step/dir, 1 up/down and 2 quadrature)")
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

    def __init__(self, hal: Hal, types: List[int]):
        self.comp = Component(hal, "stepgen")
        self.types = list(types)
        self.n = n = len(types)
        self.chans = ffi.new("dk_stepgen[]", n)
        self.cparams = ffi.new("dk_stepgen_params[]", n)
        self.cpins = ffi.new("dk_stepgen_pins[]", n)
        self.state = ffi.new("dk_stepgen_hal *", {"n_channels": n, "channels": self.chans,
                                                  "params": self.cparams, "pins": self.cpins})
        for i in range(n):
            if lib.dk_stepgen_init_type(self.chans + i, self.cparams + i, types[i]) < 0:
                raise HalError(f"stepgen: cannot initialise channel {i}")
        self.pins = [self._pins(i) for i in range(n)]
        self.params = [self._params(i) for i in range(n)]
        c = self.comp
        # make-pulses checks its pins' pointers again after a link or unlink
        c.changed = self._repointed
        c.export_c("make-pulses", "dk_stepgen_make_pulses_funct", self.state, quiet=True)
        c.export_c("update-freq", "dk_stepgen_update_freq_funct", self.state)
        c.export_c("capture-position", "dk_stepgen_capture_position_funct", self.state)
        c.ready()
        hal.add_fault_source(self.faults)

    def _repointed(self) -> None:
        self.state.pulse_pins_checked = False

    def _pins(self, i: int) -> dict:
        slots = self.cpins + i
        pins = [(name, kind, d, name.replace("-", "_")) for name, kind, d in _PINS]
        pins += [(name, BIT, OUT, field) for name, field in zip(_OUTPUTS[self.types[i]],
                                                                ("step", "dir"))]
        return {name: self.comp.newpin(f"{i}.{name}", kind, d, ffi.addressof(slots, field))
                for name, kind, d, field in sorted(pins)}

    def _params(self, i: int) -> dict:
        chan, params = self.chans + i, self.cparams + i
        out = {"frequency": self.comp.newparam(f"{i}.frequency", FLOAT, RO,
                                               ffi.addressof(chan, "freq")),
               "rawcounts": self.comp.newparam(f"{i}.rawcounts", S32, RO,
                                               ffi.addressof(chan, "rawcount"))}
        for name, field in _TUNABLE[self.types[i]].items():  # the C defaults are LinuxCNC's
            out[name] = self.comp.newparam(f"{i}.{name}", FLOAT if name in _FLOATS else U32,
                                           RW, ffi.addressof(params, field))
        return out

    def faults(self) -> List[Tuple[int, str]]:
        """(time ns, message) of each channel that has faulted."""
        out = []
        for i in range(self.n):
            chan = self.chans[i]
            if chan.fault != lib.DK_STEPGEN_FAULT_NONE:
                what = _FAULTS.get(chan.fault, "a value")
                out.append((int(chan.fault_ns), f"{self.comp.prefix}.{i}.{what} is "
                            f"{show_number(chan.fault_value)} at t = {chan.fault_ns * 1e-9:.3f} s"))
        return out


_FAULTS = {lib.DK_STEPGEN_FAULT_COMMAND: "position-cmd", lib.DK_STEPGEN_FAULT_SCALE: "position-scale",
           lib.DK_STEPGEN_FAULT_MAXVEL: "maxvel", lib.DK_STEPGEN_FAULT_MAXACCEL: "maxaccel"}


def load(hal: Hal, options: Dict[str, str]) -> Stepgen:
    """``loadrt stepgen step_type=...``."""
    if "stepgen" in hal.components:
        raise HalError("stepgen: module already loaded")
    return Stepgen(hal, parse_options(options))
