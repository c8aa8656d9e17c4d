"""LinuxCNC's ``io`` user program (iocontrol): the coolant pins M7/M8/M9 switch, the
E-stop chain, and the tool changer's handshake pins.

``loadusr io`` (LinuxCNC's launcher runs ``loadusr -Wn iocontrol io -ini INI`` when
[EMCIO]EMCIO = io; a HAL file may load it itself) makes the component ``iocontrol``
with LinuxCNC 2.9's pins, names, types and directions:

* ``iocontrol.0.coolant-mist``, ``iocontrol.0.coolant-flood`` (bit out): M7, M8 on,
  M9 both off, switched by motion's coolant events (:mod:`.motion`);
* ``iocontrol.0.emc-enable-in`` (bit in): FALSE is an E-stop: motion aborts the
  program (LinuxCNC's machine goes off).  LinuxCNC's configs loop
  ``iocontrol.0.user-enable-out`` to it; unwired, it is FALSE, and the machine
  cannot be turned on;
* ``iocontrol.0.user-enable-out`` (bit out): TRUE, the machine is out of E-stop (a
  run starts with the machine on); ``iocontrol.0.user-request-enable`` (bit out,
  FALSE: nobody presses the button); ``iocontrol.0.lube`` (bit out): TRUE once the
  machine is on, as LinuxCNC's; ``iocontrol.0.lube_level`` (bit in);
* the tool changer's: ``tool-change``, ``tool-prepare`` (bit out), ``tool-changed``,
  ``tool-prepared`` (bit in), ``tool-number``, ``tool-prep-number``,
  ``tool-prep-pocket``, ``tool-prep-index``, ``tool-from-pocket`` (s32 out): they
  exist, so that LinuxCNC's HAL files that loop them load, and stay 0/FALSE: there
  is no tool change here (the interpreter refuses M6).

Unlike LinuxCNC's, this io runs in no process of its own: it is the component and
its pins, which motion switches when a coolant event takes effect (at once, where
LinuxCNC's io takes them up on its next cycle, [EMCIO]CYCLE_TIME, 0.1 s in its
sample configs, while motion waits for it).  Its arguments: ``-ini FILE`` (taken,
not read: deltakins has no tool table).
"""
from __future__ import annotations

from typing import List

from .._hal import ffi
from .core import BIT, IN, OUT, S32, Component, Hal, HalError

NAME = "iocontrol"
# (name, type, direction, value) as LinuxCNC 2.9's io makes them, the values those of
# a machine that is on
PINS = (("coolant-flood", BIT, OUT, False), ("coolant-mist", BIT, OUT, False),
        ("emc-enable-in", BIT, IN, False), ("lube", BIT, OUT, True),
        ("lube_level", BIT, IN, False), ("tool-change", BIT, OUT, False),
        ("tool-changed", BIT, IN, False), ("tool-from-pocket", S32, OUT, 0),
        ("tool-number", S32, OUT, 0), ("tool-prep-index", S32, OUT, 0),
        ("tool-prep-number", S32, OUT, 0), ("tool-prep-pocket", S32, OUT, 0),
        ("tool-prepare", BIT, OUT, False), ("tool-prepared", BIT, IN, False),
        ("user-enable-out", BIT, OUT, True), ("user-request-enable", BIT, OUT, False))


class IoControl:
    """The iocontrol component; ``estop_slot`` is the pointer to the cell
    emc-enable-in reads (motion's C reads the E-stop through it)."""

    def __init__(self, hal: Hal):
        if getattr(hal, "iocontrol", None) is not None or NAME in hal.components:
            raise HalError(f"io: component '{NAME}' is loaded already")
        self.estop_slot = ffi.new("_Bool **")
        self.comp = c = Component(hal, NAME)
        for name, kind, d, value in PINS:
            slot = self.estop_slot if name == "emc-enable-in" else None
            c.newpin(f"0.{name}", kind, d, slot).value = value
        c.ready()
        hal.iocontrol = self


def loadusr(hal: Hal, argv: List[str]) -> IoControl:
    """``loadusr io [-ini FILE]`` (every other argument refused)."""
    words = list(argv)
    while words:
        w = words.pop(0)
        if w == "-ini" and words:
            words.pop(0)
            continue
        raise HalError(f"io: unknown argument '{w}' (io takes -ini FILE)")
    mark = hal.mark()
    try:
        return IoControl(hal)
    except BaseException:
        hal.undo(mark)
        raise
