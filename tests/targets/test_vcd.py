"""The VCD's value changes from the port's register writes in one C pass
(csrc/hal/dk_vcd.c, stepdir.Waveform): the same text, byte for byte, as the numpy
version it replaced (kept here as the reference), for random pins, writes (repeated
times, other registers, values of any bits) and chunkings; writes out of order refused
with nothing written; bad arguments refused by the C."""
import io

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from deltakins._hal import ffi, lib
from deltakins.targets.stepper import stepdir
from deltakins.targets.stepper.parport import CONTROL_INVERTED, CONTROL_PINS, DATA_PINS

BASE = 0x378


def reference_levels(w, base, pins, before):
    """(times, levels[n, pins]) after each write: the numpy version's line_levels."""
    def held(address, first):
        mine = w[:, 1] == address
        index = np.where(mine, np.arange(len(w)), -1)
        last = np.maximum.accumulate(index) if len(w) else index
        return np.where(last >= 0, w[np.maximum(last, 0), 2], first)
    data, control = held(base, before[0]), held(base + 2, before[1])
    levels = np.zeros((len(w), len(pins)), dtype=bool)
    for k, pin in enumerate(pins):
        if pin in DATA_PINS:
            levels[:, k] = (data >> DATA_PINS.index(pin)) & 1
        else:
            bit = ((control >> CONTROL_PINS.index(pin)) & 1).astype(bool)
            levels[:, k] = bit != (pin in CONTROL_INVERTED)
    return w[:, 0], levels, (int(data[-1]), int(control[-1])) if len(w) else before


class Reference:
    """The numpy version's Waveform.add, over the same header."""

    def __init__(self, ids):
        self.lines = np.array([f"{level}{i}\n" for level in "01" for i in ids], dtype=object)
        self.n = len(ids)
        self.levels = np.zeros(self.n, dtype=bool)
        self.last_ns = 0
        self.text = []

    def add(self, times, levels):
        if not len(times):
            return
        previous = np.vstack([self.levels[None, :], levels[:-1]])
        rows, cols = np.nonzero(levels != previous)
        self.levels = levels[-1].copy()
        if not len(rows):
            return
        at = times[rows]
        for k, (r, c) in enumerate(zip(rows, cols)):
            if at[k] != (at[k - 1] if k else self.last_ns):
                self.text.append(f"#{at[k]}\n")
            self.text.append(self.lines[int(levels[r, c]) * self.n + c])
        self.last_ns = int(at[-1])


def both(pins, chunks):
    """(the C's text of the changes, the reference's), the writes fed chunk by chunk."""
    fh = io.StringIO()
    wave = stepdir.Waveform(fh, pins, BASE)
    header = fh.getvalue()
    ids = [line.split()[3] for line in header.splitlines() if line.startswith("$var")]
    ref, registers = Reference(ids), (0, 0)
    for w in chunks:
        wave.add(w)
        times, levels, registers = reference_levels(w, BASE, pins, registers)
        ref.add(times, levels)
    assert wave.changes == sum(1 for t in ref.text if not t.startswith("#"))
    assert wave.last_ns == ref.last_ns
    return fh.getvalue()[len(header):], "".join(ref.text)


OUT_PINS = list(DATA_PINS) + list(CONTROL_PINS)
write = st.tuples(st.integers(0, 3), st.sampled_from([BASE, BASE + 1, BASE + 2, 0x278]),
                  st.integers(0, 255))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(OUT_PINS), min_size=1, max_size=12, unique=True),
       st.lists(write, max_size=60), st.lists(st.integers(0, 60), max_size=4))
def test_the_c_pass_writes_the_numpy_versions_text(pins, rows, cuts):
    # times as steps of 0-3 ns from 0: repeated times, changes at the header's #0
    t = np.cumsum([r[0] for r in rows]).astype(np.int64)
    w = np.array([(ti, a, v) for ti, (_, a, v) in zip(t, rows)], dtype=np.int64).reshape(-1, 3)
    edges = sorted({0, len(w), *[min(c, len(w)) for c in cuts]})
    chunks = [w[a:b] for a, b in zip(edges, edges[1:])] or [w]
    ours, theirs = both(pins, chunks)
    assert ours == theirs


def test_a_run_of_steps_gives_the_same_text_as_the_numpy_version():
    # a step train on pin 3 with dir on pin 2 and the inverted pin 1 on the control
    # register, over many writes: the long case of a run
    rng = np.random.default_rng(7)
    n = 20000
    t = np.cumsum(rng.integers(0, 20000, n)).astype(np.int64)
    a = rng.choice([BASE, BASE + 2], n)
    v = rng.integers(0, 256, n)
    w = np.column_stack([t, a, v]).astype(np.int64)
    ours, theirs = both([1, 2, 3, 14, 17], [w[:7000], w[7000:7000], w[7000:]])
    assert ours == theirs and ours.count("\n") > 10000


def test_writes_out_of_time_order_are_refused_with_nothing_written():
    fh = io.StringIO()
    wave = stepdir.Waveform(fh, [2, 3], BASE)
    wave.add(np.array([[100, BASE, 1]]))
    text = fh.getvalue()
    for bad in ([[50, BASE, 2]], [[200, BASE, 2], [150, BASE, 0]]):
        with pytest.raises(ValueError, match="not in time order"):
            wave.add(np.array(bad))
        assert fh.getvalue() == text and wave.changes == 1 and wave.last_ns == 100
    ids = [line.split()[3] for line in text.splitlines() if line.startswith("$var")]
    assert text.endswith(f"#100\n1{ids[0]}\n")  # pin 2, bit 0 of the data register
    wave.add(np.array([[100, BASE, 3]]))  # (at the last time written: in order, no #time)
    assert fh.getvalue() == text + f"1{ids[1]}\n" and wave.changes == 2


def test_the_c_refuses_bad_arguments():
    fh = io.StringIO()
    wave = stepdir.Waveform(fh, [2, 3], BASE)
    c = wave._c
    out = ffi.new("char[]", 1000)
    w = ffi.new("int64_t[]", [1, BASE, 1])
    assert lib.dk_vcd_bound(ffi.NULL, 1) == -lib.DK_BAD_ARGUMENT
    assert lib.dk_vcd_bound(c, -1) == -lib.DK_BAD_ARGUMENT
    assert lib.dk_vcd_bound(c, 2 ** 62) == -lib.DK_BAD_ARGUMENT  # (its size overflows)
    bound = lib.dk_vcd_bound(c, 1)
    assert bound > 0
    assert lib.dk_vcd_changes(c, ffi.NULL, 1, out, 1000) == -lib.DK_BAD_ARGUMENT
    assert lib.dk_vcd_changes(c, w, 1, ffi.NULL, 1000) == -lib.DK_BAD_ARGUMENT
    assert lib.dk_vcd_changes(c, w, 1, out, bound - 1) == -lib.DK_BAD_ARGUMENT
    assert lib.dk_vcd_changes(c, w, -1, out, 1000) == -lib.DK_BAD_ARGUMENT
    for field, value in (("n_pins", -1), ("n_pins", 65)):
        saved = getattr(c, field)
        setattr(c, field, value)
        assert lib.dk_vcd_changes(c, w, 1, out, 1000) == -lib.DK_BAD_ARGUMENT
        setattr(c, field, saved)
    bit = c.bit[0]
    c.bit[0] = 8
    assert lib.dk_vcd_changes(c, w, 1, out, 1000) == -lib.DK_BAD_ARGUMENT
    c.bit[0] = bit
    assert c.changes == 0 and fh.getvalue().endswith("$end\n")  # (nothing written)
    assert lib.dk_vcd_changes(c, w, 1, out, 1000) > 0 and c.changes == 1


def test_a_pin_that_is_no_output_line_is_refused():
    with pytest.raises(ValueError, match="pin 10 is not an output line"):
        stepdir.Waveform(io.StringIO(), [2, 10], BASE)
