"""A HAL like LinuxCNC's: components with typed pins and parameters, signals, functions
run by threads in simulated time, and halcmd files to wire them (:mod:`.halcmd`).

The module-level names mirror LinuxCNC's Python ``hal`` module, so that a script written
for it reads the same here: ``h = hal.component("name")``, ``h.newpin("in",
hal.HAL_FLOAT, hal.HAL_IN)``, ``h.ready()``, ``h["in"]``, ``hal.new_sig``,
``hal.connect``, ``hal.get_value``, ``hal.set_p``.  They act on one default HAL
(:func:`default_hal`); pass ``hal=`` to work on another.
"""
from typing import Optional

from .core import (BIT, FLOAT, IN, IO, OUT, RO, RW, S32, S64, U32, U64, Component, Hal,
                   HalError, Pin, Signal, Thread)
from .halcmd import Halcmd, HalFileError

HAL_BIT, HAL_FLOAT, HAL_S32, HAL_U32, HAL_S64, HAL_U64 = BIT, FLOAT, S32, U32, S64, U64
HAL_IN, HAL_OUT, HAL_IO, HAL_RO, HAL_RW = IN, OUT, IO, RO, RW

__all__ = ["BIT", "FLOAT", "IN", "IO", "OUT", "RO", "RW", "S32", "S64", "U32", "U64",
           "HAL_BIT", "HAL_FLOAT", "HAL_S32", "HAL_U32", "HAL_S64", "HAL_U64",
           "HAL_IN", "HAL_OUT", "HAL_IO", "HAL_RO", "HAL_RW",
           "Component", "Hal", "HalError", "HalFileError", "Halcmd", "Pin", "Signal", "Thread",
           "component", "new_sig", "connect", "disconnect", "get_value", "set_p", "set_s",
           "component_exists", "pin_has_writer", "default_hal"]

_DEFAULT: Optional[Hal] = None


def default_hal() -> Hal:
    """The HAL the module-level functions act on (made on first use)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = Hal()
    return _DEFAULT


def component(name: str, hal: Optional[Hal] = None) -> Component:
    """A user component, as LinuxCNC's ``hal.component(name)``."""
    return Component(hal or default_hal(), name)


def new_sig(name: str, kind: str, hal: Optional[Hal] = None) -> Signal:
    return (hal or default_hal()).newsig(name, kind)


def connect(pin: str, signal: str, hal: Optional[Hal] = None) -> None:
    (hal or default_hal()).link(pin, signal)


def disconnect(pin: str, hal: Optional[Hal] = None) -> None:
    (hal or default_hal()).unlink(pin)


def get_value(name: str, hal: Optional[Hal] = None):
    """The value of a pin, parameter or signal, by its full name."""
    h = hal or default_hal()
    name = h.aliases.get(name, name)
    for table in (h.pins, h.params, h.signals):
        if name in table:
            return table[name].value
    raise HalError(f"'{name}' is neither a pin, a parameter nor a signal")


def set_p(name: str, value, hal: Optional[Hal] = None) -> None:
    """``setp``: with halcmd's rules (not on an output or linked pin)."""
    (hal or default_hal()).setp(name, str(value))


def set_s(name: str, value, hal: Optional[Hal] = None) -> None:
    (hal or default_hal()).sets(name, str(value))


def component_exists(name: str, hal: Optional[Hal] = None) -> bool:
    return name in (hal or default_hal()).components


def pin_has_writer(name: str, hal: Optional[Hal] = None) -> bool:
    """True when the pin's signal has an output (or I/O) pin driving it."""
    pin = (hal or default_hal()).pin(name)
    return pin.signal is not None and (pin.signal.writer is not None or bool(pin.signal.bidirs))
