"""The HAL's values, as LinuxCNC's: the types and directions, the text halcmd reads and
prints of a value, the C cells that hold them, HalError and the rules of a name (what
the HAL's other modules all build on).

Values: bit is bool; float is a double; s32/u32/s64/u64 are integers checked against
their range.  halcmd's text of a number is C's (``strtol``: 0x hex and 0 octal;
``strtod``: hex floats too), but a float that is not finite (nan, inf, 1e400) is
refused where LinuxCNC's halcmd takes it: it would reach the motors.
"""
from __future__ import annotations

import math
import re
from typing import Union

from .. import limits
from .._hal import ffi

BIT, FLOAT, S32, U32, S64, U64 = "bit", "float", "s32", "u32", "s64", "u64"
TYPES = (BIT, FLOAT, S32, U32, S64, U64)
IN, OUT, IO = "in", "out", "io"
RO, RW = "ro", "rw"
RANGES = {S32: (-2**31, 2**31 - 1), U32: (0, 2**32 - 1), S64: (-2**63, 2**63 - 1),
          U64: (0, 2**64 - 1)}

Value = Union[bool, float, int]


_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def escape(text: str) -> str:
    """``text`` with its control characters as ``\\xNN``: what a message quotes of a
    file (a NUL, an ESC that would drive the terminal) is shown, not sent."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)


class HalError(ValueError):
    """A HAL rule broken, in LinuxCNC's words (control characters escaped)."""

    def __init__(self, message: object = ""):
        super().__init__(escape(str(message)))


_BAD_NAME = re.compile(r"[\s\x00-\x1f\x7f-\x9f]")


def check_name(what: str, name: str) -> str:
    """A HAL name (component, pin, parameter, signal, function, thread, alias): 1 to
    HAL_NAME_LEN characters, none of them a space or a control character."""
    if not isinstance(name, str) or not name:
        raise HalError(f"{what} name {name!r}: a name is needed")
    if len(name) > limits.HAL_NAME_LEN:
        raise HalError(f"{what} name '{name[:60]}{'...' * (len(name) > 60)}' is too long "
                       f"({len(name)} characters, at most {limits.HAL_NAME_LEN})")
    if _BAD_NAME.search(name):
        raise HalError(f"{what} name '{name}' has a space or a control character")
    return name


def show_number(value: float) -> str:
    """A float in a fault's message: nan, inf, -inf, or its shortest digits."""
    return repr(float(value)) if math.isfinite(value) else str(float(value))


def coerce(kind: str, value, name: str = "") -> Value:
    """A value of the HAL type ``kind``, from a Python value or halcmd text (a Python
    float may be NaN: what a component computes is its own; halcmd text may not)."""
    if isinstance(value, str):
        return parse(kind, value, name)
    if kind == BIT:
        return bool(value)
    try:
        if kind == FLOAT:
            return float(value)
        v = int(value)
    except (TypeError, ValueError, OverflowError):
        raise HalError(f"value {value!r} invalid for {kind} {name}".rstrip()) from None
    lo, hi = RANGES[kind]
    if not lo <= v <= hi:
        raise HalError(f"value {value} out of range for {kind} {name}".rstrip())
    return v


_C_INTEGER = re.compile(r"[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
_C_HEX_FLOAT = re.compile(r"[+-]?0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)([pP][+-]?[0-9]+)?")


def c_integer(text: str) -> int:
    """An integer as C's strtol(text, NULL, 0) reads a whole word: decimal, 0x hex, 0
    octal (ValueError otherwise; no Python 0b, 0o or underscores)."""
    t = text.strip()
    if not _C_INTEGER.fullmatch(t):
        raise ValueError(text)
    sign, digits = (-1, t[1:]) if t[0] == "-" else (1, t.lstrip("+"))
    if digits[:2].lower() == "0x":
        return sign * int(digits[2:], 16)
    if len(digits) > 1 and digits[0] == "0":
        return sign * int(digits[1:], 8)
    return sign * int(digits)


def c_float(text: str) -> float:
    """A number as C's strtod reads a whole word (decimal or hex, nan and inf too),
    ValueError otherwise (no Python underscores)."""
    t = text.strip()
    if "_" in t or not t:
        raise ValueError(text)
    if _C_HEX_FLOAT.fullmatch(t):
        return float.fromhex(t)
    return float(t)


def parse(kind: str, text: str, name: str = "") -> Value:
    """A halcmd value: TRUE/FALSE/1/0 for bits, C-style numbers for the others; a
    float that is not finite is refused."""
    t = text.strip()
    try:
        if kind == BIT:
            low = t.lower()
            if low in ("1", "true"):
                return True
            if low in ("0", "false"):
                return False
            raise ValueError
        if kind == FLOAT:
            v = c_float(t)
            if not math.isfinite(v):
                raise HalError(f"value '{text}' is not a finite number: refused for "
                               f"{' '.join(['float', name]).strip()} (NaN and infinity would "
                               "reach the motors)")
            return v
        v = c_integer(t)
    except ValueError as exc:
        if isinstance(exc, HalError):
            raise
        raise HalError(f"value '{text}' invalid for {kind.upper() if kind == BIT else kind} "
                       f"{name}".rstrip()) from None
    return coerce(kind, v, name)


def fmt(kind: str, value: Value) -> str:
    """As halcmd prints a value (getp, show)."""
    if kind == BIT:
        return "TRUE" if value else "FALSE"
    if kind == FLOAT:
        if not math.isfinite(value):
            return str(value)
        return f"{value:.7g}" if value != int(value) or abs(value) >= 1e7 else str(int(value))
    if kind == U32:  # halcmd shows unsigned values in hex
        return f"0x{value:08X}"
    if kind == U64:
        return f"0x{value:016X}"
    return str(value)


# Every pin, parameter and signal value is a C cell (LinuxCNC's HAL shared memory):
# C functions read and write them through pointers, Python through the cell.
CTYPES = {BIT: "_Bool *", FLOAT: "double *", S32: "int32_t *", U32: "uint32_t *",
          S64: "int64_t *", U64: "uint64_t *"}


def new_cell(kind: str):
    return ffi.new(CTYPES[kind])  # zeroed: FALSE, 0.0, 0


def _put(cell, kind: str, value, name: str) -> None:
    """value into a cell: as is when it is already of the cell's type (the fast path),
    else coerced (numpy scalars, floats for bits; out of range is a HalError)."""
    try:
        cell[0] = value
    except (TypeError, OverflowError):
        cell[0] = coerce(kind, value, name)
