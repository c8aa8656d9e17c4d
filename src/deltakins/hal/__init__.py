"""A HAL like LinuxCNC's: components with typed pins and parameters, signals, functions
run by threads in simulated time, and halcmd files to wire them (:mod:`.halcmd`)."""
from .core import (BIT, FLOAT, IN, IO, OUT, RO, RW, S32, S64, U32, U64, Component, Hal,
                   HalError, Pin, Signal, Thread)
from .halcmd import Halcmd, HalFileError

__all__ = ["BIT", "FLOAT", "IN", "IO", "OUT", "RO", "RW", "S32", "S64", "U32", "U64",
           "Component", "Hal", "HalError", "HalFileError", "Halcmd", "Pin", "Signal", "Thread",
           "component"]


def component(name: str, hal: "Hal | None" = None) -> Component:
    """A user component, as LinuxCNC's ``hal.component(name)``."""
    return Component(hal or _default(), name)


_DEFAULT = None


def _default() -> Hal:
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = Hal()
    return _DEFAULT
