"""The run's trace stream (deltakins.trace.TraceStream) against the numpy it was written
in: the same rows written, the same fault at the same row, and the summary's figures
(peak joint speeds, the path error, the lines) to the last bit, chunk after chunk,
on random chunks with repeated times, NaN and infinite values, and columns past the
checked ones."""
from __future__ import annotations

import io
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import deltakins as dk
from deltakins.trace import COLUMNS, EXTRA_AXES, TraceStream
from support import ROOT

ROBOT = dk.Delta.from_ini(ROOT / "configs" / "sim.ini")


class NumpyStream:
    """The figures as numpy computed them, row by row of the same chunks."""

    def __init__(self, width):
        self.width, self.peak, self.err, self.lines, self.last, self.fault = \
            width, np.zeros(width), 0.0, set(), None, None
        self.samples = 0

    def __call__(self, t, cmd, fb, pts, line):
        if not len(t) or self.fault is not None:
            return
        fb_xyz = ROBOT.forward(fb[:, :3])
        finite = (np.isfinite(cmd[:, :3]).all(axis=1) & np.isfinite(fb[:, :3]).all(axis=1)
                  & np.isfinite(pts[:, :self.width]).all(axis=1) & np.isfinite(fb_xyz).all(axis=1))
        if not finite.all():
            k = int(np.argmin(finite))
            self.fault = f"not finite at t = {t[k]:.3f} s"  # (the stream names the columns too)
            t, cmd, fb, fb_xyz, pts, line = t[:k], cmd[:k], fb[:k], fb_xyz[:k], pts[:k], line[:k]
            if not len(t):
                return
        if self.last is not None:
            tt = np.concatenate([[self.last[0]], t])
            cc = np.concatenate([self.last[1][None, :], cmd])
        else:
            tt, cc = t, cmd
        self.last = (float(tt[-1]), np.array(cc[-1]))
        if len(tt) >= 2:
            with np.errstate(invalid="ignore"):  # (times of inf: inf - inf is NaN, kept out)
                dt = np.diff(tt)
            keep = dt > 1e-12
            if keep.any():
                with np.errstate(all="ignore"):
                    v = (np.abs(np.diff(cc, axis=0)[keep]) / dt[keep][:, None]).max(axis=0)
                self.peak = np.fmax(self.peak, v[:self.width])
        err = np.linalg.norm(fb_xyz - pts[:, :3], axis=1)
        self.err = max(self.err, float(np.max(err)))
        self.lines.update(line.tolist())
        self.samples += len(t)


def chunk(data, n, width, t0):
    """n rows near the robot's home, a few times repeated, a few values spoilt."""
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    pts = np.column_stack([rng.uniform(-200, 200, n), rng.uniform(-200, 200, n),
                           rng.uniform(-1100, -900, n), rng.uniform(-90, 90, (n, width - 3))])
    cmd = np.column_stack([ROBOT.inverse(pts[:, :3]), pts[:, 3:]])
    fb = cmd + rng.normal(0, 1e-3, cmd.shape)
    t = t0 + 0.001 * np.cumsum(rng.choice([0.0, 1.0, 1.0, 1.0], n))  # repeated times too
    line = rng.integers(1, 5, n).astype(np.int32)
    for _ in range(data.draw(st.integers(0, 2))):  # values that are not finite
        target = data.draw(st.sampled_from([cmd, fb, pts, t]))
        row = data.draw(st.integers(0, n - 1))
        value = data.draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        if target.ndim == 1:
            target[row] = value
        else:
            target[row, data.draw(st.integers(0, target.shape[1] - 1))] = value
    return t, cmd, fb, pts, line


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_the_stream_gives_what_numpy_gave(data):
    width = data.draw(st.integers(4, 6))
    out = io.StringIO()
    stream, ref = TraceStream(ROBOT, out, width=width), NumpyStream(width)
    t0 = 0.0
    for _ in range(data.draw(st.integers(1, 4))):
        t, cmd, fb, pts, line = chunk(data, data.draw(st.integers(1, 40)), width, t0)
        t0 = float(t[-1]) + 0.001 if math.isfinite(t[-1]) else t0 + 1.0
        stream(t, cmd, fb, pts, line)
        ref(t, cmd, fb, pts, line)
        assert (stream.fault is None) == (ref.fault is None)
        if ref.fault is not None:  # the columns named, then the same time
            named, _, when = stream.fault.partition(" not finite")
            assert "not finite" + when == ref.fault
            assert set(named.split(", ")) <= set(COLUMNS[1:14] + EXTRA_AXES)
        assert stream.samples == ref.samples and stream.lines == ref.lines
        np.testing.assert_array_equal(stream.peak_joint_speed, ref.peak)  # to the bit
        assert stream.max_path_error == ref.err
    rows = out.getvalue().splitlines()
    assert len(rows) == 1 + ref.samples  # the header, then every row before a fault


def test_a_chunk_the_c_refuses_is_an_error_not_a_crash():
    stream = TraceStream(ROBOT, width=4)
    t = np.zeros(3)
    bad = np.zeros((3, 3))  # three joints: fewer than the trace's width
    with pytest.raises(ValueError, match="a trace chunk of 3 joints .* on a trace 4 wide"):
        stream(t, bad, bad, np.zeros((3, 4)), np.ones(3, np.int32))


def test_the_c_checks_its_arguments():
    from deltakins._hal import ffi, lib

    a = np.zeros(64)
    p = ffi.from_buffer("double[]", a)
    flag, last, err = ffi.new("int32_t *"), ffi.new("double *"), ffi.new("double *")
    ok = dict(n=2, wc=4, wp=4, width=4)

    def call(**kw):
        v = {**ok, **kw}
        args = [kw.get(name, p) for name in ("t", "cmd", "fb", "pts", "fb_xyz")]
        return lib.dk_trace_chunk(v["n"], v["wc"], v["wp"], v["width"], *args, flag, last, p, err, p)
    assert call() == 2
    for bad in (dict(n=-1), dict(width=2), dict(width=5), dict(wc=2, width=2), dict(wp=3),
                dict(t=ffi.NULL), dict(fb_xyz=ffi.NULL)):
        assert call(**bad) == -lib.DK_BAD_ARGUMENT, bad
