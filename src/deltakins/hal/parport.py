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

from .._kinematics import ffi, lib
from .core import BIT, IN, OUT, RW, U32, Batch, BatchForm, Component, Hal, HalError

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
        # write_packed's C buffers, made once: the registers, the waves' bit positions
        # and the kept writes (grown to the largest batch)
        self._state = ffi.new("uint8_t[3]")
        self._wave_bits = ffi.new("uint8_t[16]")
        self._out = ffi.new("int64_t[]", 0)
        self._out_capacity = 0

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

    def write_packed(self, waves: Optional[np.ndarray], wave_bits: List[int], levels: int,
                     flip: int, registers: int, write: Optional[Tuple[int, int]],
                     reset: Optional[Tuple[int, int, int]], k: int) -> None:
        """k ticks of parport.N.write and/or reset at once, as write() one by one would
        do them, in one C call (csrc/dk_parport.c documents the arguments): ``write``
        is (first time, step), ``reset`` (first time, step, mask of the -reset lines)."""
        n_regs = bin(registers).count("1")
        calls = (write is not None) + (reset is not None)
        if not calls or not registers or k <= 0:
            return
        need = 3 * n_regs * calls * k
        if self._out_capacity < need:  # grown, never shrunk: one buffer for every batch
            self._out = ffi.new("int64_t[]", need)
            self._out_capacity = need
        state = self._state
        state[0], state[1] = self.data, self.control
        state[2] = (lib.DK_PARPORT_DATA if 0 in self._written else 0) | \
            (lib.DK_PARPORT_CONTROL if 2 in self._written else 0)
        n_waves = 0 if waves is None else len(wave_bits)
        if n_waves:
            self._wave_bits[0:n_waves] = wave_bits
        w_t0, w_dt = write if write is not None else (0, 0)
        r_t0, r_dt, r_mask = reset if reset is not None else (0, 0, 0)
        n = lib.dk_parport_pack(k, n_waves, ffi.from_buffer("uint8_t[]", waves) if n_waves else ffi.NULL,
                                self._wave_bits, levels, flip, r_mask, registers,
                                write is not None, w_t0, w_dt, reset is not None, r_t0, r_dt,
                                self.base, state, self._out, need // 3)
        if n < 0:
            raise HalError(f"parport 0x{self.base:x}: bad batch of register writes ({n})")
        self.data, self.control = state[0], state[1]
        if state[2] & lib.DK_PARPORT_DATA:
            self._written.add(0)
        if state[2] & lib.DK_PARPORT_CONTROL:
            self._written.add(2)
        self.write_count += n_regs * calls * k
        if n:
            flat = iter(ffi.unpack(self._out, 3 * n))
            self.writes.extend(zip(flat, flat, flat))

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
        self._hw_flip = sum(bit for pin, bit, _, _ in self._line_table
                            if bit >= 0x100 and CONTROL_PINS[bit.bit_length() - 9] in CONTROL_INVERTED)
        self._registers = ((lib.DK_PARPORT_DATA if any(p in DATA_PINS for p in self.out_pins) else 0)
                           | (lib.DK_PARPORT_CONTROL if any(p in CONTROL_PINS for p in self.out_pins)
                              else 0))
        self._reset_time = self.params[f"{pre}.reset-time"]
        # write's time, which reset reads, per tick: a key for the batching rule (the
        # times themselves go from write_batch to reset_batch in the batch's job)
        last_write = ("last-write", self)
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

    def _lines(self) -> List[Tuple[object, int, object, object]]:
        """Per output line: (pin, its bit in dk_parport_pack's 16-bit word (data bits
        0-7, control bits 8-11), invert, reset)."""
        out = []
        for word_bit, lines in ((0, DATA_PINS), (8, CONTROL_PINS)):
            for p in lines:
                if p in self.out_pins:
                    out.append((self.pins[f"{p}-out"], 1 << (word_bit + lines.index(p)),
                                self.params[f"{self.pre}.pin-{p:02d}-out-invert"],
                                self.params[f"{self.pre}.pin-{p:02d}-out-reset"]))
        return out

    def _sample(self, batch: Batch) -> List:
        """The output lines over the batch, as dk_parport_pack takes them: the waves (a
        row a line, the lines with per-tick values), their bits, the constant lines'
        HAL levels and the flips (invert xor the hardware's inversion)."""
        arrays = batch.arrays
        waves, bits = [], []
        levels, flip = 0, self._hw_flip
        for pin, bit, invert, _ in self._line_table:
            value = arrays.get(pin.signal)  # None: no signal, or constant over the batch
            if value is None:
                value = pin.value
            elif isinstance(value, np.ndarray):
                waves.append(value)
                bits.append(bit.bit_length() - 1)
                value = False  # its level comes from the wave
            if value:
                levels |= bit
            if invert.value:
                flip ^= bit
        matrix = None
        if waves:
            matrix = np.array(waves)
            if matrix.shape != (len(waves), batch.k):  # a wave given as one value
                matrix = np.array([np.broadcast_to(w, (batch.k,)) for w in waves])
            if matrix.dtype != np.bool_ and matrix.dtype != np.uint8:
                matrix = matrix != 0  # a bit pin's wave: true where non-zero
            matrix = matrix.view(np.uint8)
        return [matrix, bits, levels, flip]

    def _batch_job(self, batch: Batch) -> List:
        """This batch's write and reset, applied to the port in one C call once every
        function has run (the 'changed' test depends on the order of the writes):
        [sample, write (t0, step), reset (t0, step, mask)]."""
        key = ("parport-writes", self)
        job = batch.data.get(key)
        if job is None:
            job = batch.data[key] = [None, None, None]
            batch.at_end(lambda: self._apply(job, batch.k))
        return job

    def _apply(self, job: List, k: int) -> None:
        (waves, bits, levels, flip), write, reset = job
        self.regs.write_packed(waves, bits, levels, flip, self._registers, write, reset, k)

    def write_batch(self, batch: Batch) -> None:
        job = self._batch_job(batch)
        job[0] = self._sample(batch)
        job[1] = (batch.start_ns, batch.period)
        self.last_write_ns = batch.start_ns + (batch.k - 1) * batch.period

    def reset_batch(self, batch: Batch) -> None:
        """reset() for each tick; the write times are this batch's when write ran
        before reset in each tick (reset cannot run before write in a batch: it reads
        what write writes), else the one time of the last write before it."""
        key = ("parport-writes", self)
        job = batch.data.get(key)
        wrote = job is not None and job[1] is not None
        if not wrote and self.last_write_ns is None:
            return
        mask = 0
        for _, bit, _, reset in self._line_table:
            if reset.value:
                mask |= bit
        if not mask:
            return
        reset_time = int(self._reset_time.value)
        if job is None:
            job = self._batch_job(batch)
        if not wrote:
            # the lines now, as reset() reads them; all resets at the last write's time
            job[0] = self._sample(batch)
            job[2] = (self.last_write_ns + reset_time, 0, mask)
        else:
            job[2] = (batch.start_ns + reset_time, batch.period, mask)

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


__all__ = ["PortRegisters", "Parport", "load_parport", "parse_cfg"]
