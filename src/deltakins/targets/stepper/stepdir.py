"""The step/dir chain of a stepper machine, as a run sees it from outside the HAL: which
port pins each joint's steps go out on, the step-rate ceiling a config must respect,
the waveform on the port (VCD, GTKWave's save file) and what the drivers counted.
"""
from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ...config import ConfigError, Ini
from ...hal.core import Hal
from .parport import output_line
from ..._hal import ffi, lib
from ...records import record


@record
class StepChannel:
    """One joint's step/dir chain: its stepgen channel and the port pins it drives."""
    joint: int
    stepgen: int
    step_pin: Optional[int]       # connector pin, None: not on the port
    dir_pin: Optional[int]
    driver: Optional[int]         # the stepdriver channel reading those pins


def _readers(hal: Hal, pin_name: str) -> List[str]:
    pin = hal.pins.get(pin_name)
    if pin is None or pin.signal is None:
        return []
    return [p.name for p in pin.signal.readers]


def _port_pin(hal: Hal, pin_name: str) -> Optional[int]:
    for name in _readers(hal, pin_name):
        if name.startswith("parport.0.pin-") and name.endswith("-out"):
            return int(name[len("parport.0.pin-"):-len("-out")])
    return None


def step_channels(hal: Hal) -> List[StepChannel]:
    """Per joint whose motor-pos-cmd feeds a stepgen: the chain, found from the nets."""
    out = []
    drivers = getattr(hal, "stepdrivers", None)
    for j in range(16):
        cmd = f"joint.{j}.motor-pos-cmd"
        if cmd not in hal.pins:
            break
        channel = next((int(name.split(".")[1]) for name in _readers(hal, cmd)
                        if name.startswith("stepgen.") and name.endswith(".position-cmd")), None)
        if channel is None:
            continue
        step = _port_pin(hal, f"stepgen.{channel}.step")
        direction = _port_pin(hal, f"stepgen.{channel}.dir")
        driver = None
        if drivers is not None:
            driver = next((k for k in range(drivers.n)
                           if drivers.drivers[k].step_pin == step and step is not None), None)
        out.append(StepChannel(j, channel, step, direction, driver))
    return out


def step_rate_ceiling(hal: Hal, channel: int, base_ns: int) -> float:
    """stepgen's own limit, steps/s: 1/(steplen + stepspace), each rounded up to whole
    base periods (a steplen of 0 is one period), as update-freq rounds them; step type
    2 (quadrature) has no stepspace: 1/steplen."""
    def periods(ns: int, least: int) -> int:
        return max(-(-int(ns) // base_ns), least)
    steplen = periods(hal.getp(f"stepgen.{channel}.steplen"), 1)
    space = f"stepgen.{channel}.stepspace"
    stepspace = periods(hal.getp(space), 0) if space in hal.params else 0
    return 1e9 / ((steplen + stepspace) * base_ns)


def check_step_rates(ini: Ini, hal: Hal) -> None:
    """A joint whose MAX_VELOCITY asks more steps a second than its stepgen can make
    would silently lag its command: refused before the run, naming the INI line."""
    base_ns = int(ini.number("EMCMOT", "BASE_PERIOD", 0) or 0)
    if base_ns <= 0:
        return
    for ch in step_channels(hal):
        section = f"JOINT_{ch.joint}"
        vmax = ini.number(section, "MAX_VELOCITY", 0.0)
        scale = abs(hal.getp(f"stepgen.{ch.stepgen}.position-scale"))
        ceiling = step_rate_ceiling(hal, ch.stepgen, base_ns)
        if vmax * scale > ceiling * (1 + 1e-12):
            raise ConfigError(ini.path, ini.line_of(section, "MAX_VELOCITY"),
                              f"[{section}]MAX_VELOCITY {vmax:g} x SCALE {scale:g} = "
                              f"{vmax * scale:.0f} steps/s is more than stepgen.{ch.stepgen} can "
                              f"make: {ceiling:.0f} steps/s = 1/(steplen + stepspace) with "
                              f"steplen {hal.getp(f'stepgen.{ch.stepgen}.steplen')} ns and "
                              f"stepspace {_stepspace(hal, ch.stepgen)} ns rounded up to base "
                              f"periods of {base_ns} ns (lower MAX_VELOCITY or SCALE, or shorten "
                              "the base period)")


def _stepspace(hal: Hal, channel: int) -> int:
    name = f"stepgen.{channel}.stepspace"
    return int(hal.getp(name)) if name in hal.params else 0


# -- the waveform on the connector ---------------------------------------------------

def pin_bits(pins: Sequence[int]) -> Tuple[List[int], List[int], List[int]]:
    """Each output pin's register (0 data, 1 control), bit there, and the hardware's
    inversion (parport.output_line), as three lists."""
    lines = []
    for pin in pins:
        line = output_line(pin)
        if line is None:
            raise ValueError(f"pin {pin} is not an output line of the port")
        lines.append(line)
    return ([r for r, _, _ in lines], [b for _, b, _ in lines], [int(i) for _, _, i in lines])


def used_pins(hal: Hal) -> List[int]:
    """The port's output pins on a signal (what the config wires), in pin order."""
    pins = []
    for name, pin in hal.pins.items():
        if name.startswith("parport.0.pin-") and name.endswith("-out") and pin.signal is not None:
            pins.append(int(name[len("parport.0.pin-"):-len("-out")]))
    return sorted(pins)


def require_pyvcd() -> None:
    """--vcd needs pyvcd (an extra): said before the run, not after it."""
    try:
        import vcd  # noqa: F401
    except ImportError:
        raise ImportError("--vcd needs pyvcd: pip install 'deltakins[vcd]'") from None


def write_vcd(path: str, writes, base: int, pins: Sequence[int], end_ns: int) -> int:
    """The port's output pins as an IEEE 1364 VCD (timescale 1 ns, scope parport.0, a
    1-bit wire pin_NN_out each, time 0 = the run's t = 0); returns the changes written."""
    w = np.asarray(writes, dtype=np.int64).reshape(-1, 3)
    with open(path, "w") as fh:
        wave = Waveform(fh, pins, base)
        wave.add(w)
        wave.close(max(int(end_ns), int(w[-1, 0]) if len(w) else 0))
    return wave.changes


class Waveform:
    """The VCD of the port's pins: pyvcd writes the header (the scope, a wire per pin,
    their levels at 0 in $dumpvars), then the value changes of the port's writes go in
    the same format, ``#time`` and ``0id`` / ``1id`` lines, from one C pass over them
    (csrc/hal/dk_vcd.c: a run has hundreds of thousands)."""

    def __init__(self, fh, pins: Sequence[int], base: int, before: Tuple[int, int] = (0, 0)):
        """``base``: the port's address (its data register; the control register is
        base+2); ``before``: the data and control registers before the first write."""
        from vcd import VCDWriter

        self.fh = fh
        regs, bits, inverts = pin_bits(pins)
        # scope_sep other than ".": the scope is the one named parport.0, as the HAL names it
        self.vcd = VCDWriter(fh, timescale="1 ns", date="", version="deltakins", scope_sep="/",
                             comment="parallel port output pins on the connector")
        wires = [self.vcd.register_var("parport.0", f"pin_{p:02d}_out", "wire", size=1, init=False)
                 for p in pins]
        self.vcd.flush()  # the header, and #0 with every wire low
        ids = [w.ident for w in wires]
        # the C struct and the arrays it points to (kept alive with it)
        self._arrays = (ffi.new("int32_t[]", regs or [0]), ffi.new("int32_t[]", bits or [0]),
                        ffi.new("uint8_t[]", inverts or [0]),
                        ffi.new("char[]", "".join(ids).encode("ascii")),
                        ffi.new("int32_t[]", list(np.cumsum([len(i) for i in ids])) or [0]),
                        ffi.new("uint8_t[]", max(len(pins), 1)))
        reg, bit, invert, text, ends, levels = self._arrays
        self._c = ffi.new("dk_vcd_wave *", {
            "n_pins": len(pins), "reg": reg, "bit": bit, "invert": invert, "ids": text,
            "id_end": ends, "data_address": base, "control_address": base + 2,
            "data": before[0], "control": before[1], "levels": levels, "last_ns": 0})

    @property
    def changes(self) -> int:
        return int(self._c.changes)

    @property
    def last_ns(self) -> int:
        """The last #time written."""
        return int(self._c.last_ns)

    def add(self, writes: np.ndarray) -> None:
        """The port's writes (rows of time ns, address, value, in time order): the
        value changes they make."""
        w = np.ascontiguousarray(writes, dtype=np.int64).reshape(-1, 3)
        bound = lib.dk_vcd_bound(self._c, len(w))
        if bound < 0:
            raise ValueError(f"dk_vcd_bound refused {len(w)} writes")
        out = np.empty(max(bound, 1), dtype=np.uint8)
        n = lib.dk_vcd_changes(self._c, ffi.from_buffer("int64_t[]", w), len(w),
                               ffi.from_buffer("char[]", out), bound)
        if n == -lib.DK_VCD_NOT_IN_ORDER:
            raise ValueError("the port's writes are not in time order")
        if n < 0:
            raise ValueError(f"dk_vcd_changes refused {len(w)} writes ({n})")
        self.fh.write(out[:n].tobytes().decode("ascii"))

    def close(self, end_ns: int) -> None:
        """The end time (the run's last instant), and pyvcd's own close."""
        if end_ns > self.last_ns:
            self.fh.write(f"#{int(end_ns)}\n")
            self._c.last_ns = int(end_ns)
        self.vcd.close()


class VcdStream:
    """The port's output pins written to a VCD as the run goes (what write_vcd writes
    at once): ``feed()`` after each stretch of simulated time takes the port's writes
    since the last one, ``close(end_ns)`` ends the file."""

    def __init__(self, path: str, hal: Hal):
        self.port = hal.parports[0]
        self.base = self.port.regs.base
        self.pins = used_pins(hal)
        self.fh = open(path, "w")
        try:
            self.wave = Waveform(self.fh, self.pins, self.base)
        except BaseException:
            self.fh.close()
            raise

    @property
    def changes(self) -> int:
        return self.wave.changes

    def feed(self) -> None:
        w = np.asarray(self.port.regs.drain(), dtype=np.int64).reshape(-1, 3)
        if len(w):
            self.wave.add(w)

    def close(self, end_ns: int) -> None:
        try:
            self.feed()
            self.wave.close(int(end_ns))
        finally:
            self.fh.close()


def write_gtkw(path: str, vcd_path: str, channels: List[StepChannel], pins: Sequence[int]) -> None:
    """A GTKWave save file: the pins grouped by joint (step, dir), then the others."""
    from vcd.gtkw import GTKWSave

    grouped = set()
    with open(path, "w") as fh:
        save = GTKWSave(fh)
        save.dumpfile(vcd_path)
        save.treeopen("parport.0")
        for ch in channels:
            members = [p for p in (ch.step_pin, ch.dir_pin) if p is not None]
            if not members:
                continue
            with save.group(f"joint {ch.joint}"):
                for p, role in zip(members, ("step", "dir")):
                    save.trace(f"parport.0.pin_{p:02d}_out", alias=f"j{ch.joint} {role} (pin {p})")
                    grouped.add(p)
        others = [p for p in pins if p not in grouped]
        if others:
            with save.group("other outputs"):
                for p in others:
                    save.trace(f"parport.0.pin_{p:02d}_out")


# -- what the drivers counted --------------------------------------------------------------

@record
class JointSteps:
    """One joint's step/dir count after a run: steps, peak rate, timing violations."""
    joint: int
    steps: int              # the driver's count (or the stepgen's, without drivers)
    peak_rate: float        # steps/s
    violations: int         # timing violations the driver saw
    position: float         # deg: steps / SCALE


def joint_steps(hal: Hal) -> List[JointSteps]:
    drivers = getattr(hal, "stepdrivers", None)
    out = []
    for ch in step_channels(hal):
        if drivers is not None and ch.driver is not None:
            s = drivers.summary(ch.driver)
            out.append(JointSteps(ch.joint, s["counts"], s["peak_rate"], s["violations"], s["position"]))
        else:
            counts = int(hal.getp(f"stepgen.{ch.stepgen}.counts"))
            out.append(JointSteps(ch.joint, counts, math.nan, 0,
                                  float(hal.getp(f"stepgen.{ch.stepgen}.position-fb"))))
    return out
