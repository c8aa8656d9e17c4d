"""hal_parport, emulated: LinuxCNC's parallel-port driver over three emulated registers.

``loadrt hal_parport cfg="0x378 out"`` makes ``parport.0`` with LinuxCNC's pins,
parameters and functions.  The port itself is a :class:`PortRegisters`: the data register
at base+0 (pins 2-9 = bits 0-7), status at base+1 (pins 15, 13, 12, 10, 11 = bits 3-7,
pin 11 inverted by the hardware) and control at base+2 (pins 1, 14, 16, 17 = bits 0-3,
pins 1, 14 and 17 inverted by the hardware).  Every register write is kept with its
time, which is what a driver or a waveform behind the port sees.
"""
from __future__ import annotations

import shlex
from typing import Dict, List, Optional, Tuple

from .core import BIT, IN, OUT, RO, RW, U32, Component, Hal, HalError

DATA_PINS = tuple(range(2, 10))          # bits 0-7 of base+0
STATUS_PINS = (15, 13, 12, 10, 11)       # bits 3-7 of base+1
CONTROL_PINS = (1, 14, 16, 17)           # bits 0-3 of base+2
STATUS_INVERTED = {11}                   # the hardware inverts these lines
CONTROL_INVERTED = {1, 14, 17}
MODES = ("out", "in", "x")


class PortRegisters:
    """Three 8-bit registers as the CPU sees them, and the levels on the connector."""

    def __init__(self, base: int):
        self.base = base
        self.data = 0
        self.control = 0
        self.inputs: Dict[int, bool] = {pin: False for pin in STATUS_PINS}  # connector levels
        # (time ns, address, value) of every write that changed a register: what the
        # lines do (a write of the same value changes nothing on the connector, and
        # keeping those would grow by tens of thousands a second)
        self.writes: List[Tuple[int, int, int]] = []
        self.write_count = 0
        self._written: set = set()

    def write(self, time_ns: int, offset: int, value: int) -> None:
        if offset == 0:
            old, self.data = self.data, value & 0xFF
        elif offset == 2:
            old, self.control = self.control, value & 0x0F
        else:
            raise HalError(f"parport 0x{self.base:x}: register base+{offset} is read-only")
        self.write_count += 1
        if value & 0xFF != old or offset not in self._written:
            self._written.add(offset)
            self.writes.append((time_ns, self.base + offset, value & 0xFF))

    def status(self) -> int:
        """The status register as read: input levels, pin 11 inverted."""
        byte = 0
        for bit, pin in enumerate(STATUS_PINS, start=3):
            if self.inputs[pin] != (pin in STATUS_INVERTED):
                byte |= 1 << bit
        return byte

    def level(self, pin: int) -> bool:
        """The level on a connector pin now (outputs from the registers)."""
        if pin in DATA_PINS:
            return bool(self.data >> DATA_PINS.index(pin) & 1)
        if pin in CONTROL_PINS:
            return bool(self.control >> CONTROL_PINS.index(pin) & 1) != (pin in CONTROL_INVERTED)
        return self.inputs[pin]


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
            base = int(w, 0)
        except ValueError:
            raise HalError(f"hal_parport: cfg '{cfg}': '{w}' is neither an address nor a mode") from None
        ports.append((base, "out"))
    if not ports:
        raise HalError('hal_parport: no port given (cfg="0x378 out")')
    return ports


class Parport:
    """One port: its HAL pins and parameters over a PortRegisters."""

    def __init__(self, comp: Component, index: int, base: int, mode: str):
        self.comp, self.hal = comp, comp.hal
        self.regs = PortRegisters(base)
        pre = f"parport.{index}"
        data_out = mode in ("out", "x") and mode != "in"
        # "x" turns the control pins into inputs (open collector); "in" the data pins
        self.out_pins = ([p for p in DATA_PINS if data_out] +
                         [p for p in CONTROL_PINS if mode != "x"])
        self.in_pins = sorted(STATUS_PINS + (DATA_PINS if not data_out else ()) +
                              (CONTROL_PINS if mode == "x" else ()))
        self.pins: Dict[str, object] = {}
        for pin in range(1, 18):
            if pin in self.out_pins:
                self.pins[f"{pin}-out"] = comp.newpin(f"{pre}.pin-{pin:02d}-out", BIT, IN)
                comp.newparam(f"{pre}.pin-{pin:02d}-out-invert", BIT, RW)
                comp.newparam(f"{pre}.pin-{pin:02d}-out-reset", BIT, RW)
            elif pin in self.in_pins:
                self.pins[f"{pin}-in"] = comp.newpin(f"{pre}.pin-{pin:02d}-in", BIT, OUT)
                self.pins[f"{pin}-in-not"] = comp.newpin(f"{pre}.pin-{pin:02d}-in-not", BIT, OUT)
        comp.newparam(f"{pre}.debug1", U32, RW)
        comp.newparam(f"{pre}.debug2", U32, RW)
        comp.newparam(f"{pre}.reset-time", U32, RW)
        self.params = comp.params
        self.pre = pre
        self.last_write_ns: Optional[int] = None
        comp.export(f"{pre}.read", lambda period: self.read())
        comp.export(f"{pre}.write", lambda period: self.write())
        comp.export(f"{pre}.reset", lambda period: self.reset())

    def _param(self, name: str):
        return self.params[f"{self.pre}.{name}"].value

    def _levels(self, reset: bool = False) -> Dict[int, bool]:
        levels = {}
        for pin in self.out_pins:
            invert = self._param(f"pin-{pin:02d}-out-invert")
            if reset and self._param(f"pin-{pin:02d}-out-reset"):
                levels[pin] = bool(invert)  # the reset value: the pin's HAL 'false'
            else:
                levels[pin] = bool(self.pins[f"{pin}-out"].value) != bool(invert)
        return levels

    def _store(self, time_ns: int, levels: Dict[int, bool]) -> None:
        data_pins = [p for p in DATA_PINS if p in levels]
        if data_pins:
            self.regs.write(time_ns, 0, sum(1 << DATA_PINS.index(p) for p in data_pins if levels[p]))
        control_pins = [p for p in CONTROL_PINS if p in levels]
        if control_pins:
            byte = 0
            for p in control_pins:
                if levels[p] != (p in CONTROL_INVERTED):
                    byte |= 1 << CONTROL_PINS.index(p)
            self.regs.write(time_ns, 2, byte)

    def read(self) -> None:
        status = self.regs.status()
        for bit, pin in enumerate(STATUS_PINS, start=3):
            level = bool(status >> bit & 1) != (pin in STATUS_INVERTED)
            self.pins[f"{pin}-in"].value = level
            self.pins[f"{pin}-in-not"].value = not level
        for pin in self.in_pins:
            if pin not in STATUS_PINS:  # data or control lines used as inputs
                level = self.regs.inputs.get(pin, False)
                self.pins[f"{pin}-in"].value = level
                self.pins[f"{pin}-in-not"].value = not level

    def write(self) -> None:
        self.last_write_ns = self.hal.time_ns
        self._store(self.hal.time_ns, self._levels())

    def reset(self) -> None:
        """reset-time after the write of this period, the -reset pins back to 'false'
        (what lets a stepgen make a step every base period)."""
        if self.last_write_ns is None:
            return
        if not any(self._param(f"pin-{p:02d}-out-reset") for p in self.out_pins):
            return
        self._store(self.last_write_ns + int(self._param("reset-time")), self._levels(reset=True))


def load_parport(hal: Hal, cfg: str) -> List[Parport]:
    comp = Component(hal, "hal_parport", prefix="")
    ports = [Parport(comp, k, base, mode) for k, (base, mode) in enumerate(parse_cfg(cfg))]
    comp.export("parport.read-all", lambda period: [p.read() for p in ports] and None)
    comp.export("parport.write-all", lambda period: [p.write() for p in ports] and None)
    comp.ready()
    hal.parports = ports  # type: ignore[attr-defined]
    return ports


__all__ = ["PortRegisters", "Parport", "load_parport", "parse_cfg", "RO"]
