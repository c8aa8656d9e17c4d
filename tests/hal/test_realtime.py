"""hal.realtime: the wall-clock pacer, latency-test and run --realtime.

Timing bounds are loose on purpose: CI machines are shared and noisy; what is checked
is that the schedule is the right one and really is paced, not how tight it is.
"""
import subprocess
import sys
import time

from support import ROOT

from deltakins.hal import Hal
from deltakins.hal.core import Component
from deltakins.hal.realtime import run_realtime


def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "deltakins", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=timeout)


def test_pacer_keeps_a_1khz_servo_thread_on_schedule():
    hal = Hal()
    hal.newthread("servo-thread", 1_000_000)
    hal.start()
    t0 = time.perf_counter()
    st = run_realtime(hal, 1.0)
    wall = time.perf_counter() - t0
    s = st.threads["servo-thread"]
    assert abs(s.ticks - 1000) <= 1
    starts = s.deadlines + s.jitter
    mean_period = (starts[-1] - starts[0]) / (len(starts) - 1)
    assert abs(mean_period - 1e6) < 0.01 * 1e6
    assert s.p50_us < 1000.0 and (s.jitter >= 0).all()  # never early: it waits for deadlines
    assert wall >= 0.99 and hal.time_ns == 1_000_000_000


def _logged_hal(log):
    hal = Hal()
    comp = Component(hal, "probe")
    for name, period in (("fast", 250_000), ("slow", 1_000_000)):
        hal.newthread(f"{name}-thread", period)
        comp.export(name, lambda p, name=name: log.append((name, hal.time_ns, p)))
        hal.addf(f"probe.{name}", f"{name}-thread")
    hal.start()
    return hal


def test_pacer_runs_the_schedule_of_hal_advance():
    simulated, paced = [], []
    a, b = _logged_hal(simulated), _logged_hal(paced)
    for span in (0.0503, 0.02):  # twice: the second continues from where the first ended
        a.advance(span)
        run_realtime(b, span)
    # same calls, same order (fast first at shared instants), same times and periods
    assert paced == simulated
    names = [n for n, _, _ in simulated]
    assert names.count("slow") == 70 and names.count("fast") == 281
    assert names[names.index("slow") - 1] == "fast"
    assert a.time_ns == b.time_ns


def test_pacer_until_stops_early():
    hal = Hal()
    hal.newthread("servo-thread", 1_000_000)
    hal.start()
    st = run_realtime(hal, 10.0, until=lambda: hal.threads["servo-thread"].ticks >= 20)
    assert st.stopped_early and st.threads["servo-thread"].ticks == 20 and st.wall_s < 5


def test_latency_test_command():
    proc = _cli("latency-test", "--seconds", "0.5")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "base-thread" in out and "servo-thread" in out and "max jitter:" in out
    assert "p50" in out and "p99" in out and "histogram" in out and "steps/s" in out


def test_the_latency_verdict():
    """latency-test's checks and verdict, as hal.realtime gives them to the command."""
    from deltakins.hal.realtime import (LATENCY_TEST_MAX_SECONDS, jitter_verdict, latency_problem,
                                        max_step_rate)

    assert latency_problem(25_000, 1_000_000, 5.0) is None
    assert latency_problem(0, 1_000_000, 5.0) is None  # no base thread
    assert latency_problem(500, 1_000_000, 5.0) == (
        "the base period 500 ns is not within 1000..1000000000 ns (or 0: no base thread)")
    assert "must be shorter than the servo period" in latency_problem(1_000_000, 1_000_000, 1.0)
    assert latency_problem(25_000, 1_000_000, 2 * LATENCY_TEST_MAX_SECONDS).startswith("--seconds")
    assert latency_problem(25_000, 1_000_000, 0.0).startswith("--seconds")
    assert [jitter_verdict(j) for j in (19.9, 20.0, 49.9, 50.0)] == [
        "very good", "usable for software step generation", "usable for software step generation",
        "poor: use servo-thread-only control or hardware step generation"]
    assert abs(max_step_rate(25_000, 0.0) - 20_000.0) < 1e-6  # 1 / (2 * 25 us)
    assert abs(max_step_rate(20_000, 5.0) - 20_000.0) < 1e-6  # 1 / (2 * (20 + 5) us)


def test_run_realtime_is_paced(tmp_path):
    from deltakins.run import run_program

    prog = tmp_path / "short.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-1000\nG1 Z-990 F6000\nM2\n")
    proc = _cli("run", str(prog), "--realtime")
    assert proc.returncode == 0, proc.stderr
    assert "timing: " in proc.stdout and "overruns, servo jitter p99" in proc.stdout
    sim = _cli("run", str(prog))
    assert sim.returncode == 0 and "timing:" not in sim.stdout
    # in-process, so that interpreter start-up does not count as pacing
    t0 = time.perf_counter()
    s = run_program(prog, ROOT / "configs" / "sim.ini", realtime=True)
    wall = time.perf_counter() - t0
    assert s.duration > 0.1 and wall >= s.duration
    assert f"{s.duration:.3f} s of motion" in sim.stdout  # the same motion, only paced
    assert s.servo_jitter_max >= s.servo_jitter_p99 >= 0
