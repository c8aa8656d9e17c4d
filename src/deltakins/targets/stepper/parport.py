"""hal_parport, emulated: LinuxCNC's parallel-port driver over three emulated registers.

``loadrt hal_parport cfg="0x378 out"`` makes ``parport.0`` with LinuxCNC's pins,
parameters and functions.  The port itself is a :class:`PortRegisters`: the data register
at base+0 (pins 2-9 = bits 0-7), status at base+1 (pins 15, 13, 12, 10, 11 = bits 3-7,
pin 11 inverted by the hardware) and control at base+2 (pins 1, 14, 16, 17 = bits 0-3,
pins 1, 14 and 17 inverted by the hardware).  Every register write is kept with its
time, which is what a driver or a waveform behind the port sees: until
``regs.drain()`` takes them (a waveform written as the run goes), at most
MAX_KEPT_WRITES of them (beyond, the oldest are dropped and ``writes_array`` says so).
"""
from __future__ import annotations

import shlex
from collections.abc import MutableMapping
from typing import Dict, List, Optional, Tuple

import numpy as np

from ... import limits
from ..._hal import ffi, lib
from ...hal.core import BIT, IN, OUT, RW, U32, Component, Hal, HalError, c_integer

DATA_PINS = tuple(range(2, 10))          # bits 0-7 of base+0
STATUS_PINS = (15, 13, 12, 10, 11)       # bits 3-7 of base+1
CONTROL_PINS = (1, 14, 16, 17)           # bits 0-3 of base+2
STATUS_INVERTED = {11}                   # the hardware inverts these lines
CONTROL_INVERTED = {1, 14, 17}
MODES = ("out", "in", "x")
MAX_PORTS = 8                            # LinuxCNC's hal_parport's


def output_line(pin: int) -> Optional[Tuple[int, int, bool]]:
    """An output pin's register (0: data at base+0, 1: control at base+2), its bit
    there, and whether the hardware inverts it; None for a pin that is no output line."""
    if pin in DATA_PINS:
        return 0, DATA_PINS.index(pin), False
    if pin in CONTROL_PINS:
        return 1, CONTROL_PINS.index(pin), pin in CONTROL_INVERTED
    return None


class _Inputs(MutableMapping):
    """The levels driven into the connector's input pins (pin -> bool), in the C port."""

    def __init__(self, port, pins):
        self._port, self._pins = port, tuple(pins)

    def __getitem__(self, pin: int) -> bool:
        if pin not in self._pins:
            raise KeyError(pin)
        return bool(self._port.levels[pin - 1])

    def __setitem__(self, pin: int, level: bool) -> None:
        if pin not in self._pins:
            raise KeyError(f"pin {pin} is not an input of this port")
        self._port.levels[pin - 1] = bool(level)

    def __delitem__(self, pin: int) -> None:
        raise TypeError("a port's inputs cannot be removed")

    def __iter__(self):
        return iter(self._pins)

    def __len__(self) -> int:
        return len(self._pins)


class PortRegisters:
    """Three 8-bit registers as the CPU sees them, and the levels on the connector:
    a view of the C port (csrc/hal/components/dk_parport.c) that hal_parport's functions write."""

    def __init__(self, base: int, input_pins=STATUS_PINS):
        self.base = base
        self.port = ffi.new("dk_parport *")
        self.port.base = base
        self.inputs = _Inputs(self.port, input_pins)
        # (time ns, address, value) of every write that changed a register (and each
        # register's first): what the lines do.  The C logs them; they come here, as
        # arrays, when asked for or to make room
        self._chunks: List[np.ndarray] = []
        self._as_list: List[Tuple[int, int, int]] = []
        self._kept = 0                            # rows in _chunks
        self.max_kept = limits.MAX_KEPT_WRITES    # between two drains
        self.dropped = 0                          # writes dropped for want of a drain
        self._log = ffi.new("int64_t[]", 0)
        self.reserve(4096)

    @property
    def data(self) -> int:
        return self.port.data

    @property
    def control(self) -> int:
        return self.port.control

    @property
    def write_count(self) -> int:
        """Every register write, whether it changed the register or not."""
        return self.port.write_count

    def writes_array(self) -> np.ndarray:
        """The kept writes (since the last :meth:`drain`; all of them if it was never
        called) as an (n, 3) int64 array: time ns, address, value.  HalError when
        writes were dropped (more than MAX_KEPT_WRITES between two drains)."""
        self._drain()
        if self.dropped:
            raise HalError(f"parport 0x{self.base:x}: {self.dropped} register writes were dropped "
                           f"(more than {self.max_kept} kept): drain() them as they come")
        if len(self._chunks) > 1:
            self._chunks = [np.concatenate(self._chunks)]
        return self._chunks[0] if self._chunks else np.zeros((0, 3), dtype=np.int64)

    @property
    def writes(self) -> List[Tuple[int, int, int]]:
        """The kept writes as (time ns, address, value) tuples."""
        array = self.writes_array()
        if len(self._as_list) != len(array):
            self._as_list.extend(map(tuple, array[len(self._as_list):].tolist()))
        return self._as_list

    def drain(self) -> np.ndarray:
        """The writes logged since the last drain (all of them the first time), as
        writes_array gives them, and no longer kept: what a waveform written as the
        run goes takes after each stretch of simulated time, so that memory stays
        bounded however long the run."""
        array = self.writes_array()
        self._chunks, self._as_list, self._kept = [], [], 0
        return array

    def _drain(self) -> None:
        n = self.port.log_len
        if n:
            raw = np.frombuffer(ffi.buffer(self._log, 24 * n), dtype=np.int64)
            self._chunks.append(raw.reshape(n, 3).copy())
            self._kept += n
            self.port.log_len = 0
            while self._kept > self.max_kept:
                # nobody drains them: the oldest go (and writes_array says so)
                excess = self._kept - self.max_kept
                old = self._chunks[0]
                if len(old) <= excess:
                    self._chunks.pop(0)
                else:
                    self._chunks[0], old = old[excess:], old[:excess]
                self._kept -= len(old)
                self.dropped += len(old)
                self._as_list = []

    def reserve(self, n: int) -> None:
        """Room in the C log for n more writes (drained into the arrays first when
        there is not)."""
        if self.port.log_capacity - self.port.log_len >= n:
            return
        self._drain()
        if self.port.log_capacity < n:
            size = max(n, 2 * self.port.log_capacity)
            self._log = ffi.new("int64_t[]", 3 * size)
            self.port.log, self.port.log_capacity = self._log, size

    def write(self, time_ns: int, offset: int, value: int) -> None:
        if offset not in (0, 2):
            raise HalError(f"parport 0x{self.base:x}: register base+{offset} is read-only")
        self.reserve(1)
        if lib.dk_parport_store(self.port, time_ns, offset, value & 0xFF) < 0:
            raise HalError(f"parport 0x{self.base:x}: cannot write base+{offset}")

    def status(self) -> int:
        """The status register as read: input levels, pin 11 inverted."""
        byte = 0
        for bit, pin in enumerate(STATUS_PINS, start=3):
            if bool(self.port.levels[pin - 1]) != (pin in STATUS_INVERTED):
                byte |= 1 << bit
        return byte

    def level(self, pin: int) -> bool:
        """The level on a connector pin now (outputs from the registers)."""
        line = output_line(pin)
        if line is None:
            return bool(self.port.levels[pin - 1])
        register, bit, inverted = line
        return bool((self.control if register else self.data) >> bit & 1) != inverted


def parse_cfg(cfg: str) -> List[Tuple[int, str]]:
    """``"0x378 out 0x278 in"`` -> [(0x378, "out"), (0x278, "in")] (mode defaults to out)."""
    words = shlex.split(cfg) if cfg else []
    ports: List[Tuple[int, str]] = []
    for w in words:
        if w in MODES or w == "epp":
            if not ports:
                raise HalError(f"hal_parport: cfg '{cfg}': a mode before any address")
            if w == "epp":
                w = "out"  # EPP mode is the same pins as out for HAL
            ports[-1] = (ports[-1][0], w)
            continue
        try:
            base = c_integer(w)
        except ValueError:
            raise HalError(f"hal_parport: cfg '{cfg}': '{w}' is neither an address nor a mode") from None
        if not 0 <= base <= 0xFFFF:
            raise HalError(f"hal_parport: cfg '{cfg}': address {w} is not an I/O port address "
                           "(0 to 0xffff)")
        ports.append((base, "out"))
        if len(ports) > MAX_PORTS:
            raise HalError(f"hal_parport: cfg '{cfg}': more than {MAX_PORTS} ports")
    if not ports:
        raise HalError('hal_parport: no port given (cfg="0x378 out")')
    return ports


class Parport:
    """One port: its HAL pins and parameters, in the C port's struct."""

    def __init__(self, comp: Component, index: int, base: int, mode: str):
        self.comp, self.hal = comp, comp.hal
        pre = f"parport.{index}"
        data_out = mode in ("out", "x")
        # "x" turns the control pins into inputs (open collector); "in" the data pins
        self.out_pins = ([p for p in DATA_PINS if data_out] +
                         [p for p in CONTROL_PINS if mode != "x"])
        self.in_pins = sorted(STATUS_PINS + (DATA_PINS if not data_out else ()) +
                              (CONTROL_PINS if mode == "x" else ()))
        self.regs = PortRegisters(base, self.in_pins)
        c = self.regs.port
        c.registers = ((lib.DK_PARPORT_DATA if data_out else 0)
                       | (lib.DK_PARPORT_CONTROL if mode != "x" else 0))
        self.pins: Dict[str, object] = {}
        for pin in range(1, 18):
            if pin in self.out_pins:
                b = _word_bit(pin)
                self.pins[f"{pin}-out"] = comp.newpin(f"{pre}.pin-{pin:02d}-out", BIT, IN,
                                                      c.out + b)
                comp.newparam(f"{pre}.pin-{pin:02d}-out-invert", BIT, RW, c.invert + b)
                comp.newparam(f"{pre}.pin-{pin:02d}-out-reset", BIT, RW, c.reset + b)
                if pin in CONTROL_INVERTED:
                    c.hw_flip |= 1 << b
            elif pin in self.in_pins:
                self.pins[f"{pin}-in"] = comp.newpin(f"{pre}.pin-{pin:02d}-in", BIT, OUT,
                                                     getattr(c, "in") + pin - 1)
                self.pins[f"{pin}-in-not"] = comp.newpin(f"{pre}.pin-{pin:02d}-in-not", BIT,
                                                         OUT, c.in_not + pin - 1)
        comp.newparam(f"{pre}.debug1", U32, RW)
        comp.newparam(f"{pre}.debug2", U32, RW)
        comp.newparam(f"{pre}.reset-time", U32, RW, ffi.addressof(c, "reset_time"))
        self.params = comp.params
        self.pre = pre
        comp.export_c(f"{pre}.read", "dk_parport_read_funct", c, quiet=True)
        # write and reset each log up to two register writes a tick
        comp.export_c(f"{pre}.write", "dk_parport_write_funct", c,
                      prepare=self._room, explain=self._why, quiet=True)
        comp.export_c(f"{pre}.reset", "dk_parport_reset_funct", c,
                      prepare=self._room, explain=self._why, quiet=True)

    def _room(self, ticks: int) -> None:
        self.regs.reserve(4 * ticks)

    def _why(self, status: int) -> str:
        return f"no room for the register writes (status {status})"

    @property
    def last_write_ns(self) -> Optional[int]:
        """When write last ran (None: never), which reset's times count from."""
        c = self.regs.port
        return c.last_write_ns if c.wrote else None

    def _call(self, funct) -> None:
        self.regs.reserve(4)
        if funct(self.regs.port, self.hal.time_ns, 1) < 0:
            raise HalError(f"{self.pre}: {self._why(-1)}")

    def read(self) -> None:
        self._call(lib.dk_parport_read_funct)

    def write(self) -> None:
        self._call(lib.dk_parport_write_funct)

    def reset(self) -> None:
        """reset-time after the write of this period, the -reset pins back to 'false'
        (what lets a stepgen make a step every base period)."""
        self._call(lib.dk_parport_reset_funct)


def _replan(ports: List[Parport]) -> None:
    for p in ports:
        c = p.regs.port
        # the out lines whose pin is on no signal: the plan takes their values (a
        # setp of one comes back here)
        c.fixed = sum(1 << _word_bit(pin) for pin in p.out_pins
                      if p.pins[f"{pin}-out"].signal is None)
        c.planned = False


def _word_bit(pin: int) -> int:
    """A connector pin's bit in the two output registers' word (csrc/hal/components/dk_parport.h)."""
    register, bit, _ = output_line(pin)
    return 8 * register + bit


def load(hal: Hal, options: Dict[str, str]) -> List[Parport]:
    """``loadrt hal_parport cfg="0x378 out ..."``."""
    unknown = sorted(set(options) - {"cfg"})
    if unknown:
        raise HalError(f"hal_parport: Unknown parameter `{unknown[0]}={options[unknown[0]]}'")
    if "hal_parport" in hal.components:
        raise HalError("hal_parport: module already loaded")
    return load_parport(hal, options.get("cfg", ""))


def load_parport(hal: Hal, cfg: str) -> List[Parport]:
    comp = Component(hal, "hal_parport", prefix="")
    ports = [Parport(comp, k, base, mode) for k, (base, mode) in enumerate(parse_cfg(cfg))]
    # the C functions work out their lines once (dk_parport_plan), again after a link,
    # unlink or setp of any port's pins and parameters
    comp.changed = lambda: _replan(ports)
    _replan(ports)
    comp.export("parport.read-all", lambda period: [p.read() for p in ports] and None)
    comp.export("parport.write-all", lambda period: [p.write() for p in ports] and None)
    comp.ready()
    hal.parports = ports  # type: ignore[attr-defined]
    return ports


__all__ = ["PortRegisters", "Parport", "load_parport", "parse_cfg"]
