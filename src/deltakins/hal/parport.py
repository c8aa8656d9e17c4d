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

import numpy as np

from .core import BIT, IN, OUT, RO, RW, U32, Batch, BatchForm, Component, Hal, HalError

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
        self._previous_cache: Dict[Tuple[Tuple[int, ...], int], np.ndarray] = {}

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

    def write_chunks(self, chunks: List[Tuple[np.ndarray, int, np.ndarray]]) -> None:
        """Many writes at once, as write() one by one would do them: ``chunks`` are
        (times, offset, values) over the same k ticks, in the order each tick makes
        them (a batch of parport.N.write / reset)."""
        if not chunks:
            return
        offsets = tuple(c[1] for c in chunks)
        for o in offsets:
            if o not in (0, 2):
                raise HalError(f"parport 0x{self.base:x}: register base+{o} is read-only")
        k = len(chunks[0][0])
        values = np.array([c[2] for c in chunks]).T.ravel() & 0xFF  # tick-major order
        last = {o: j for j, o in enumerate(offsets)}  # each register's last column
        stored = values & np.tile([0xFF if o == 0 else 0x0F for o in offsets], k)
        # what each write finds in its register: the one before it in the sequence, or
        # (the first tick's first write to each register) the register now
        pad = np.zeros(len(offsets), dtype=values.dtype)
        for o, j in last.items():
            pad[j] = self.data if o == 0 else self.control
        before = np.concatenate((pad, stored))[self._previous(offsets, k)]
        changed = values != before
        for o in last:
            if o not in self._written:  # a register's first write is always kept
                changed[offsets.index(o)] = True
                self._written.add(o)
        for o, j in last.items():
            setattr(self, "data" if o == 0 else "control", int(stored[-len(offsets) + j]))
        self.write_count += values.size
        idx = np.flatnonzero(changed)
        times = np.array([c[0] for c in chunks]).T.ravel()
        addresses = self.base + np.array(offsets)[idx % len(offsets)]
        self.writes.extend(zip(times[idx].tolist(), addresses.tolist(), values[idx].tolist()))

    def _previous(self, offsets: Tuple[int, ...], k: int) -> np.ndarray:
        """For each write of a tick-major sequence (k ticks of ``offsets``), the index in
        [pad, stored] of the write before it to the same register (kept: the same
        pattern comes every batch)."""
        key = (offsets, k)
        cache = self._previous_cache
        if key not in cache:
            c = len(offsets)
            back = []
            for j, o in enumerate(offsets):
                earlier = [i for i in range(j) if offsets[i] == o]
                later = max(i for i in range(c) if offsets[i] == o)
                back.append(j - earlier[-1] if earlier else j + c - later)
            cache[key] = np.arange(c, c + c * k) - np.tile(back, k)
        return cache[key]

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
        self._line_table = self._lines()
        last_write = ("last-write", self)  # write's time, which reset reads, per tick
        comp.export(f"{pre}.read", lambda period: self.read(),
                    BatchForm(lambda batch: self.read(), writes=lambda: [
                        p.signal for p in self.pins.values() if p.dir == OUT and p.signal]))
        comp.export(f"{pre}.write", lambda period: self.write(),
                    BatchForm(self.write_batch, self._out_keys, lambda: [last_write]))
        comp.export(f"{pre}.reset", lambda period: self.reset(),
                    BatchForm(self.reset_batch, lambda: [last_write]))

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

    # -- batches: k base periods at once (see core.Batch) ------------------------------

    def _out_keys(self) -> List:
        return [self.pins[f"{p}-out"].signal for p in self.out_pins if self.pins[f"{p}-out"].signal]

    def _lines(self) -> List[Tuple[int, List[Tuple[int, object, object, object, bool]]]]:
        """Per output register: (offset, [(bit, pin, invert, reset, hardware-inverted)])."""
        out = []
        for offset, lines in ((0, DATA_PINS), (2, CONTROL_PINS)):
            rows = [(lines.index(p), self.pins[f"{p}-out"],
                     self.params[f"{self.pre}.pin-{p:02d}-out-invert"],
                     self.params[f"{self.pre}.pin-{p:02d}-out-reset"], p in CONTROL_INVERTED)
                    for p in lines if p in self.out_pins]
            if rows:
                out.append((offset, rows))
        return out

    def _chunks(self, batch: Batch, times: np.ndarray, reset: bool = False) -> List:
        """_store's writes for each tick of the batch: (times, offset, bytes) per
        register.  The pins constant over the batch make one constant byte; only the
        bits of pins with a waveform are packed tick by tick, xor'd onto it."""
        chunks = []
        for offset, rows in self._line_table:
            const, waves, wave_bits = 0, [], []
            for bit, pin, invert, reset_param, hw_inverted in rows:
                flip = bool(invert.value) != hw_inverted  # the bit is the HAL value xor this
                value = False if reset and reset_param.value else batch.value(pin)
                if isinstance(value, np.ndarray):
                    waves.append(value)
                    wave_bits.append(bit)
                    value = False  # its flip goes in the constant byte, its wave on top
                if bool(value) != flip:
                    const |= 1 << bit
            byte = np.full(batch.k, const, dtype=np.int64)
            if waves:
                bits = np.zeros((8, batch.k), dtype=bool)
                bits[wave_bits] = waves
                byte ^= np.packbits(bits, axis=0, bitorder="little")[0]
            chunks.append((times, offset, byte))
        return chunks

    def _batch_writes(self, batch: Batch) -> List:
        """This batch's register writes, made by write and reset and applied to the
        port in tick order once every function has run (the 'changed' test depends on
        the order)."""
        key = ("parport-writes", self)
        if key not in batch.data:
            chunks: List = []
            batch.data[key] = chunks
            batch.at_end(lambda: self.regs.write_chunks(chunks))
        return batch.data[key]

    def write_batch(self, batch: Batch) -> None:
        times = batch.times()
        batch.arrays[("last-write", self)] = times
        self.last_write_ns = int(times[-1])
        self._batch_writes(batch).extend(self._chunks(batch, times))

    def reset_batch(self, batch: Batch) -> None:
        """reset() for each tick; the write times are this batch's when write ran
        before reset in each tick, else the one time of the last write before it."""
        writes = batch.arrays.get(("last-write", self))
        if writes is None:
            if self.last_write_ns is None:
                return
            writes = np.full(batch.k, self.last_write_ns, dtype=np.int64)
        if not any(self._param(f"pin-{p:02d}-out-reset") for p in self.out_pins):
            return
        times = writes + int(self._param("reset-time"))
        self._batch_writes(batch).extend(self._chunks(batch, times, reset=True))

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
