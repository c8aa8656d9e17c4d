"""LinuxCNC's ``sampler``: FIFOs of samples of HAL pins, taken in real time by a C
function (csrc/hal/components/dk_sampler.c) and read by a user program (``halsampler``, see
:mod:`.halsampler`, or Python through :meth:`Sampler.read`).

``loadrt sampler depth=D0[,D1...] cfg=S0[,S1...]`` makes ``sampler.0``, ``sampler.1``...
with LinuxCNC 2.9's pins: ``sampler.N.pin.M`` (in, typed by the M-th letter of the
cfg string: f float, b bit, s s32, u u32, either case; 1 to 21 letters),
``sampler.N.enable`` (in, TRUE), ``sampler.N.full`` (out), ``sampler.N.curr-depth``
(s32 out), ``sampler.N.overruns`` and ``sampler.N.sample-num`` (s32 io), and one
function per FIFO, ``sampler.N``.  Every call with enable TRUE takes one row: the
sample number, then every pin.  The FIFO behaves as LinuxCNC's (dk_sampler.h): it
holds depth - 1 rows, a sample taken when it is full is dropped and counted in
overruns, and curr-depth is LinuxCNC's count (one short once the ring has wrapped).
Each row also keeps the HAL time of its tick.

Stricter than LinuxCNC, which loads what it can and says little: a cfg letter that
is not f b s u, a depth below 1, and depth= and cfg= lists of different lengths are
errors here.
"""
from __future__ import annotations

from typing import Dict, List, Optional, Tuple, Union

import numpy as np

from .. import limits
from .._hal import ffi, lib
from .core import BIT, FLOAT, IN, IO, OUT, S32, U32, Component, Function, Hal, HalError, c_integer

MAX_CHANNELS = 8                      # LinuxCNC's MAX_SAMPLERS
MAX_PINS = lib.DK_SAMPLER_MAX_PINS    # LinuxCNC's HAL_STREAM_MAX_PINS (21)
ROW_BYTES = 8                         # a value, and a row's time, are 8 bytes each
# cfg letter -> (HAL type, the dk_sampler field of its pointer)
LETTERS = {"f": (FLOAT, "f"), "b": (BIT, "b"), "s": (S32, "s"), "u": (U32, "u")}


def parse_cfg(cfg: str, name: str = "sampler") -> List[str]:
    """The HAL types of a cfg string, with LinuxCNC's words for a bad one."""
    if not cfg:
        raise HalError(f"{name}: empty cfg string: one letter (f, b, s or u) per pin")
    if len(cfg) > MAX_PINS:
        raise HalError(f"{name}: cfg '{cfg}': more than {MAX_PINS} items")
    for c in cfg:
        if c.lower() not in LETTERS:
            raise HalError(f"{name}: cfg '{cfg}': unknown type '{c}', must be F, B, U, or S")
    return [LETTERS[c.lower()][0] for c in cfg]


class Sampler:
    """One FIFO, ``sampler.N``: its pins, its C state, and the reader's side."""

    def __init__(self, comp: Component, index: int, depth: int, cfg: str):
        self.index, self.depth, self.cfg = index, depth, cfg
        self.name = f"sampler.{index}"
        self.types = parse_cfg(cfg, self.name)
        self.width = 1 + len(self.types)
        self.c = ffi.new("dk_sampler *")
        self._rows = ffi.new("double[]", depth * self.width)
        self._times = ffi.new("int64_t[]", depth)
        rc = lib.dk_sampler_init(self.c, cfg.encode("ascii"), depth, self._rows, self._times)
        if rc != len(self.types):
            raise HalError(f"{self.name}: bad FIFO (depth={depth}, cfg='{cfg}')")
        c, pre = self.c, f"{index}."
        # LinuxCNC's order of creation
        self.full = comp.newpin(pre + "full", BIT, OUT, ffi.addressof(c, "full"))
        self.enable = comp.newpin(pre + "enable", BIT, IN, ffi.addressof(c, "enable"))
        self.enable.value = True
        self.curr_depth = comp.newpin(pre + "curr-depth", S32, OUT, ffi.addressof(c, "curr_depth"))
        self.overruns = comp.newpin(pre + "overruns", S32, IO, ffi.addressof(c, "overruns"))
        self.sample_num = comp.newpin(pre + "sample-num", S32, IO, ffi.addressof(c, "sample_num"))
        self.pins = []
        for m, letter in enumerate(cfg.lower()):
            kind, field = LETTERS[letter]
            slot = getattr(c, field) + m
            self.pins.append(comp.newpin(f"{pre}pin.{m}", kind, IN, slot))
        self.function: Function = comp.export_c(str(index), "dk_sampler_funct", c,
                                                explain=self._why)

    def _why(self, status: int) -> str:
        return f"bad sampler state (status {status}): a pin pointer or the FIFO was broken"

    # -- the reader's side (LinuxCNC's hal_stream_read) ---------------------------------

    @property
    def rows_waiting(self) -> int:
        """Rows in the FIFO now (the true count: curr-depth is LinuxCNC's)."""
        n = lib.dk_sampler_rows(self.c)
        if n < 0:
            raise HalError(f"{self.name}: bad FIFO")
        return int(n)

    @property
    def overrun_count(self) -> int:
        """Samples dropped because the FIFO was full (the stream's own count, which a
        setp of the overruns pin does not change)."""
        return int(self.c.num_overruns)

    def read(self, max_rows: Optional[int] = None, times: bool = False
             ) -> Union[np.ndarray, Tuple[np.ndarray, np.ndarray]]:
        """Take rows out of the FIFO, oldest first: at most max_rows (None: all).  A
        float array of shape (n, 1 + pins), column 0 the sample number (0, 1, 2...: it
        counts the rows written, so dropped samples leave no gap), the pins after it in
        cfg order (bits 0/1).  times=True: (times_ns, rows), times_ns the int64 HAL time
        of each row's tick."""
        waiting = self.rows_waiting
        if max_rows is None:
            n = waiting
        else:
            if int(max_rows) != max_rows or max_rows < 0:
                raise ValueError(f"max_rows must be a count >= 0, not {max_rows!r}")
            n = min(int(max_rows), waiting)
        rows = np.empty((n, self.width), dtype=np.float64)
        stamps = np.empty(n, dtype=np.int64)
        if n:
            got = lib.dk_sampler_read(self.c, ffi.from_buffer("double[]", rows),
                                      ffi.from_buffer("int64_t[]", stamps), n)
            if got != n:
                raise HalError(f"{self.name}: reading the FIFO failed ({got})")
        return (stamps, rows) if times else rows


def _list(options: Dict[str, str], key: str) -> List[str]:
    text = options.get(key, "")
    return text.split(",") if text else []


def load(hal: Hal, options: Dict[str, str]) -> List[Sampler]:
    """``loadrt sampler depth=D0[,D1...] cfg=S0[,S1...]``: the FIFOs, also in
    ``hal.samplers``."""
    unknown = set(options) - {"depth", "cfg"}
    if unknown:
        raise HalError(f"sampler: unknown module argument '{sorted(unknown)[0]}'")
    depths, cfgs = _list(options, "depth"), _list(options, "cfg")
    if not depths or not cfgs:
        raise HalError("SAMPLER: ERROR: no channels specified (loadrt sampler depth=D cfg=S)")
    for key, values in (("depth", depths), ("cfg", cfgs)):
        if len(values) > MAX_CHANNELS:
            raise HalError(f"sampler: {key}={options[key]}: can only take {MAX_CHANNELS} arguments")
    if len(depths) != len(cfgs):
        raise HalError(f"sampler: depth={options['depth']} and cfg={options['cfg']} differ in "
                       f"length: one depth per cfg string")
    parsed, total = [], 0
    for k, (d, cfg) in enumerate(zip(depths, cfgs)):
        try:
            depth = c_integer(d)
        except ValueError:
            raise HalError(f"sampler: depth '{d}' of sampler.{k} is not a number") from None
        if depth < 1:
            raise HalError(f"sampler: depth={depth} for sampler.{k}: at least 1 (a FIFO of "
                           "depth D holds D - 1 samples)")
        n = len(parse_cfg(cfg, f"sampler.{k}"))
        total += depth * (2 + n) * ROW_BYTES  # the values, the sample number, the time
        if total > limits.MAX_SAMPLER_BYTES:
            raise HalError(f"sampler: depth={depth} for sampler.{k} is too large: the FIFOs would "
                           f"take {total / 2**20:.0f} MiB, more than the "
                           f"{limits.MAX_SAMPLER_BYTES // 2**20} MiB allowed")
        parsed.append((depth, cfg))
    if "sampler" in hal.components:
        raise HalError("sampler: module already loaded")
    comp = Component(hal, "sampler")
    samplers = [Sampler(comp, k, depth, cfg) for k, (depth, cfg) in enumerate(parsed)]
    comp.ready()
    hal.samplers = samplers  # type: ignore[attr-defined]
    return samplers
