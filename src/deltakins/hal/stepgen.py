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

from operator import is_not
from typing import Dict, List

import numpy as np

from .._kinematics import ffi, lib
from .core import BIT, FLOAT, IN, OUT, RO, RW, S32, U32, Batch, BatchForm, Component, Hal, HalError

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


def _check(rc: int, what: str) -> None:
    if rc < 0:
        raise HalError(f"{what}: bad argument ({rc})")


class Stepgen:
    """All channels of one ``loadrt stepgen``: the C state and the HAL objects."""

    def __init__(self, hal: Hal, n: int):
        self.comp = Component(hal, "stepgen")
        self.n = n
        self.chans = ffi.new("dk_stepgen[]", n)
        self.cparams = ffi.new("dk_stepgen_params[]", n)
        self.step_out = ffi.new("uint8_t[]", n)
        self.dir_out = ffi.new("uint8_t[]", n)
        self.counts_out = ffi.new("int32_t *")
        self.fb_out = ffi.new("double *")
        for i in range(n):
            _check(lib.dk_stepgen_init(self.chans + i, self.cparams + i), "stepgen init")
        self.pins = [self._pins(i) for i in range(n)]
        self.params = [self._params(i) for i in range(n)]
        # the per-call lookups done once: channel and parameter pointers, the HAL objects
        # each function touches, and the parameters' bytes (update-freq compares them to
        # see whether the C rounded or clamped anything)
        self._chan_ptrs = [self.chans + i for i in range(n)]
        self._param_ptrs = [self.cparams + i for i in range(n)]
        self._param_bytes = [ffi.buffer(self.cparams + i) for i in range(n)]
        self._tunables = [[q[name] for name in _TUNABLE] for q in self.params]
        self._loaded: List[List] = [[None] * len(_TUNABLE) for _ in range(n)]  # as the C has them
        self._frequency = [q["frequency"] for q in self.params]
        self._enable_pins = [p["enable"] for p in self.pins]
        self._pulse_outs = [(p["step"], p["dir"], q["rawcounts"]) for p, q in zip(self.pins, self.params)]
        self._capacity = 0
        self._grow(64)
        self.comp.export("make-pulses", self.make_pulses,
                         BatchForm(self.make_pulses_batch, self._enable_keys, self._pulse_keys))
        self.comp.export("update-freq", self.update_freq)
        self.comp.export("capture-position", self.capture_position)
        self.comp.ready()

    def _pins(self, i: int) -> dict:
        return {name: self.comp.newpin(f"{i}.{name}", kind, d) for name, kind, d in _PINS}

    def _params(self, i: int) -> dict:
        out = {"frequency": self.comp.newparam(f"{i}.frequency", FLOAT, RO),
               "rawcounts": self.comp.newparam(f"{i}.rawcounts", S32, RO)}
        for name, field in _TUNABLE.items():
            q = self.comp.newparam(f"{i}.{name}", _PARAM_TYPES[name], RW)
            q.value = getattr(self.cparams[i], field)  # the C defaults are LinuxCNC's
            out[name] = q
        return out

    # -- the HAL's values in and out of the C structs --------------------------------

    def _load(self, i: int) -> None:
        c, q = self.cparams[i], self.params[i]
        for name, field in _TUNABLE.items():
            setattr(c, field, q[name].value)

    def _store(self, i: int) -> None:
        """Back into the HAL: LinuxCNC rewrites the parameters it rounds or clamps."""
        c, q = self.cparams[i], self.params[i]
        for name, field in _TUNABLE.items():
            q[name].value = getattr(c, field)

    # -- the three functions --------------------------------------------------------

    def make_pulses(self, period: int) -> None:
        chans, pins = self.chans, self.pins
        for i in range(self.n):
            chans[i].enable = bool(pins[i]["enable"].value)
        _check(lib.dk_stepgen_make_pulses(chans, self.n, 1, period, self.step_out,
                                          self.dir_out), "stepgen.make-pulses")
        for i in range(self.n):
            p = pins[i]
            p["step"].value = bool(self.step_out[i])
            p["dir"].value = bool(self.dir_out[i])
            self.params[i]["rawcounts"].value = chans[i].rawcount

    def _enable_keys(self) -> List:
        return [p["enable"].signal for p in self.pins if p["enable"].signal is not None]

    def _pulse_keys(self) -> List:
        return [p[name].signal for p in self.pins for name in ("step", "dir")
                if p[name].signal is not None]

    def make_pulses_batch(self, batch: Batch) -> None:
        """k base periods in one C call (when the enables hold over the batch, as they
        do when set by the servo thread), the step/dir pins' waveforms to the batch."""
        k, n = batch.k, self.n
        if k > self._capacity:
            self._grow(k)
        c_step, c_dir = self._c_step, self._c_dir
        enables = [batch.value(p) for p in self._enable_pins]
        if not any(isinstance(e, np.ndarray) for e in enables):
            self._set_enables(enables)
            _check(lib.dk_stepgen_make_pulses(self.chans, n, k, batch.period, c_step, c_dir),
                   "stepgen.make-pulses")
        else:  # an enable that changes within the batch: period by period
            for tick in range(k):
                self._set_enables([e[tick] if isinstance(e, np.ndarray) else e for e in enables])
                _check(lib.dk_stepgen_make_pulses(self.chans, n, 1, batch.period,
                                                  c_step + tick * n, c_dir + tick * n),
                       "stepgen.make-pulses")
        # Batch.publish's work, without its per-pin conversions: the pins end at the last
        # period's levels, the linked signals get the columns (views of the buffers, kept
        # per batch length: the same few lengths come every servo period)
        views = self._views.get(k)
        if views is None:
            steps, dirs = self._step[:k].view(bool), self._dir[:k].view(bool)
            views = self._views[k] = ([steps[:, i] for i in range(n)], [dirs[:, i] for i in range(n)])
        last_step = self._step[k - 1].view(bool).tolist()
        last_dir = self._dir[k - 1].view(bool).tolist()
        arrays = batch.arrays
        for i, (step_pin, dir_pin, raw) in enumerate(self._pulse_outs):
            step_pin.value = last_step[i]
            dir_pin.value = last_dir[i]
            if step_pin.signal is not None:
                arrays[step_pin.signal] = views[0][i]
            if dir_pin.signal is not None:
                arrays[dir_pin.signal] = views[1][i]
            raw.value = self.chans[i].rawcount

    def _grow(self, k: int) -> None:
        """The step/dir buffers for batches of up to k periods, made once (a batch's
        arrays live only as long as the batch, so every batch can use the same ones)."""
        self._capacity = k
        self._step = np.zeros((k, self.n), dtype=np.uint8)
        self._dir = np.zeros((k, self.n), dtype=np.uint8)
        self._c_step = ffi.from_buffer("uint8_t[]", self._step)
        self._c_dir = ffi.from_buffer("uint8_t[]", self._dir)
        self._views = {}

    def _set_enables(self, enables: List) -> None:
        for i, e in enumerate(enables):
            self.chans[i].enable = bool(e)

    def update_freq(self, period: int) -> None:
        loaded = self._loaded
        for i in range(self.n):
            p = self.pins[i]
            cmd = p["position-cmd"].value
            qs = self._tunables[i]
            values = [q.value for q in qs]
            # copy in only what the HAL changed since the C last had it (identity, not
            # equality: 0.0 and -0.0 are equal but the C must see which one it is)
            fresh = any(map(is_not, values, loaded[i]))
            if fresh:
                self._load(i)
            before = self._param_bytes[i][:]
            rc = lib.dk_stepgen_update_freq(self._chan_ptrs[i], self._param_ptrs[i], cmd,
                                            bool(p["enable"].value), period)
            if rc < 0:
                raise HalError(f"{p['position-cmd'].name}: cannot follow {cmd!r}")
            # back into the HAL after a load (the HAL gets the C's types, as it always
            # did) or when the C rounded or clamped something; else the HAL has them
            if fresh or self._param_bytes[i][:] != before:
                self._store(i)
                loaded[i] = [q.value for q in qs]
            self._frequency[i].value = self.chans[i].freq

    def capture_position(self, period: int) -> None:
        counts, fb = self.counts_out, self.fb_out
        for i in range(self.n):
            # the C reads and may fix only the scale: the other parameters need no trip
            c, scale = self.cparams[i], self._tunables[i][0]
            c.position_scale = scale.value
            _check(lib.dk_stepgen_capture_position(self._chan_ptrs[i], self._param_ptrs[i],
                                                   counts, fb),
                   "stepgen.capture-position")
            # the C's value back only when it differs (check_scale replaced a zero
            # scale): the double round trip is exact, and a new object would make
            # update-freq copy the parameters in again
            fixed = c.position_scale
            if type(scale.value) is not float or fixed != scale.value:
                scale.value = fixed
            pins = self.pins[i]
            pins["counts"].value = counts[0]
            pins["position-fb"].value = fb[0]


def load(hal: Hal, options: Dict[str, str]) -> Stepgen:
    """``loadrt stepgen step_type=...``."""
    if "stepgen" in hal.components:
        raise HalError("stepgen: module already loaded")
    return Stepgen(hal, len(parse_options(options)))
