"""The HAL's objects, as LinuxCNC's: signals, pins and parameters, each a named, typed
value in a C cell (:mod:`.values`), which a linked pin shares with its signal.  The
rules of linking them are the Hal's (:mod:`.core`)."""
from __future__ import annotations

from typing import TYPE_CHECKING, List, Optional

from .._hal import ffi
from .values import CTYPES, IN, IO, OUT, RO, RW, TYPES, HalError, Value, _put, new_cell

if TYPE_CHECKING:  # pragma: no cover
    from .core import Component


class _Valued:
    """A named, typed value in a C cell: what signals, pins and parameters share."""

    __slots__ = ("name", "type", "_cell")

    def _typed(self, what: str, name: str, kind: str, direction: str, directions) -> None:
        if kind not in TYPES:
            raise HalError(f"bad {what} type {kind!r}")
        if direction not in directions:
            raise HalError(f"bad {what} direction {direction!r}")
        self.name, self.type = name, kind

    @property
    def value(self) -> Value:
        return self._cell[0]

    @value.setter
    def value(self, v: Value) -> None:
        _put(self._cell, self.type, v, self.name)


def _check_pointer(what: str, pointer, ctype: str) -> None:
    """A C struct's field given for a pin or parameter must have its type."""
    if ffi.typeof(pointer) is not ffi.typeof(ctype):
        raise HalError(f"{what}: {ffi.typeof(pointer).cname} where {ctype} was needed")


class Signal(_Valued):
    __slots__ = ("writer", "readers", "bidirs")

    def __init__(self, name: str, kind: str):
        self.name, self.type = name, kind
        self._cell = new_cell(kind)
        self.writer: Optional["Pin"] = None
        self.readers: List["Pin"] = []
        self.bidirs: List["Pin"] = []


class Pin(_Valued):
    """A component's pin.  Its value is the signal's when linked: the pin then points
    at the signal's cell, and so does ``slot`` (the pin's pointer in a C component's
    struct, as LinuxCNC's components hold theirs) when the pin has one."""

    __slots__ = ("dir", "signal", "owner", "_own", "_slot")

    def __init__(self, name: str, kind: str, direction: str, owner: "Component", slot=None):
        self._typed("pin", name, kind, direction, (IN, OUT, IO))
        self.dir, self.owner = direction, owner
        self._own = self._cell = new_cell(kind)
        self.signal: Optional[Signal] = None
        self._slot = slot
        if slot is not None:
            _check_pointer(f"pin {name}", slot, CTYPES[kind] + "*")
            slot[0] = self._own

    @property
    def value(self) -> Value:
        return self._cell[0]

    @value.setter
    def value(self, v: Value) -> None:
        if self.signal is not None and self.dir == IN:
            return  # a linked input reads its signal; writing it changes nothing
        _put(self._cell, self.type, v, self.name)
        if self.signal is None:
            _changed(self.owner)  # a pin on no signal: the owner may hold its value

    @property
    def _value(self) -> Value:
        """The pin's own value (what it has when not on a signal)."""
        return self._own[0]

    @_value.setter
    def _value(self, v: Value) -> None:
        _put(self._own, self.type, v, self.name)
        _changed(self.owner)

    def _point(self, cell) -> None:
        self._cell = cell
        if self._slot is not None:
            self._slot[0] = cell
            _changed(self.owner)


class Param(_Valued):
    """A parameter; ``cell`` puts its value in a C struct's field."""

    __slots__ = ("dir", "owner")

    def __init__(self, name: str, kind: str, direction: str, owner: "Component", cell=None):
        self._typed("parameter", name, kind, direction, (RO, RW))
        self.dir, self.owner = direction, owner
        if cell is not None:
            _check_pointer(f"parameter {name}", cell, CTYPES[kind])
        self._cell = new_cell(kind) if cell is None else cell

    def _set_value(self, v: Value) -> None:
        _put(self._cell, self.type, v, self.name)
        _changed(self.owner)  # a C component may work from it (hal_parport's plan)

    value = _Valued.value.setter(_set_value)


def _changed(owner: "Component") -> None:
    """A C component's pin was repointed, a pin on no signal set, or one of its
    parameters set: its ``changed`` hook (when it has one) refreshes what it works out
    from them once rather than every tick (hal_parport's plan of lines)."""
    hook = getattr(owner, "changed", None)
    if hook is not None:
        hook()
