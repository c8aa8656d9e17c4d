"""The virtual robot as a HAL user component, as LinuxCNC's vismach models are:

    loadrt sampler depth=2000 cfg=ffffffffffffb
    addf sampler.0 display-thread
    net j0-pos ... => sampler.0.pin.0          (and the other pins, below)
    loadusr -Wn vrobot python3 -m deltakins.targets.virtual.vrobot

It reads the robot's state through LinuxCNC's ``sampler`` (the real-time side takes a
row every period of the thread it is in: the decimation, with each row's exact time)
and logs it to rerun (deltakins.targets.virtual.recorder), where the run asked for it
(``deltakins run --rrd OUT.rrd`` / ``--viewer``); otherwise it only says it is ready.
The sampler's pins, in order: joint.0-3.motor-pos-fb (deg), axis.x/y/z.pos-cmd (mm),
motion.current-vel (mm/s), joint.0-3.f-error (deg), the vacuum (hal/sim.hal: the or of
spindle.0.on, the coolant pins and motion.digital-out-00).  Motion's switches (every
output an M-code switched, by its pin) and its waits (M66, with #5399) go to the
recording's ``/events`` at the times they took effect.

Arguments: ``[--sampler N]`` (default 0), ``[--every S]`` seconds of simulated time
between two reads of the FIFO (default 0.25 with a viewer, so it follows the run,
10 with a file alone, fewer and larger writes).
"""
from __future__ import annotations

import sys
import time
from types import SimpleNamespace

import hal

PINS = 13  # the sampler's columns after the sample number
#: the arguments' defaults: --sampler N, --every S (None: by what is shown, see main)
DEFAULTS = {"sampler": 0, "every": None}


def _arguments(argv):
    """--sampler and --every; none given (as every shipped HAL loads it): their defaults,
    without argparse (its gettext lookups and the locale module: milliseconds of every
    run's start-up)."""
    if not argv:
        return SimpleNamespace(**DEFAULTS)
    import argparse

    from ...cli.parser import HelpFormatter

    ap = argparse.ArgumentParser(prog="vrobot", formatter_class=HelpFormatter)
    ap.add_argument("--sampler", type=int, default=DEFAULTS["sampler"])
    ap.add_argument("--every", type=float, default=DEFAULTS["every"])
    return ap.parse_args(argv)


def main(argv=None) -> None:
    args = _arguments(sys.argv[1:] if argv is None else argv)
    h = hal.component("vrobot")
    h.ready()
    try:
        # what the run asks of it is read as the HAL's threads start, not as it is
        # loaded: a run may wire its HAL before it knows (the machine's HAL, read for
        # its kinematics before the check, is the one it runs); a HAL that never starts
        # (one read for its wiring) closes it here
        time.sleep(0)
    except KeyboardInterrupt:
        return
    options = getattr(hal, "run_options", {}) or {}
    rrd, viewer = options.get("rrd"), bool(options.get("viewer"))
    if not (rrd or viewer) or "ini" not in options:
        return  # nothing to show or record: a component that only exists
    # (imported here: a run that shows and records nothing does not pay for the viewer's
    # geometry at start-up)
    from .recorder import Recorder, Seen, forward_events
    recorder = Recorder(options["ini"], rrd=rrd, viewer=viewer, say=options.get("say", print),
                        rrd_name=options.get("rrd_name"), robot=options.get("robot"))
    options["recorder"] = recorder  # the run adds what only it knows (an abort) at the end
    if not recorder.active:
        return
    fifo = hal.runtime.samplers[args.sampler]
    every = args.every if args.every is not None else (0.25 if recorder.live else 10.0)
    seen = Seen()
    try:
        while True:
            time.sleep(every)
            _forward(fifo, recorder, seen)
    except KeyboardInterrupt:
        _forward(fifo, recorder, seen)  # what came in since the last read
        raise SystemExit from None


def _forward(fifo, recorder, seen) -> None:
    from .recorder import forward_events

    forward_events(recorder, getattr(hal.runtime, "motion", None), seen)
    times_ns, rows = fifo.read(times=True)
    if len(rows) == 0:
        return
    if rows.shape[1] != 1 + PINS:
        raise ValueError(f"vrobot: the sampler has {rows.shape[1] - 1} pins, {PINS} expected "
                         "(see deltakins.targets.virtual.vrobot)")
    values = rows[:, 1:]
    recorder.add(times_ns * 1e-9, joints=values[:, 0:4], commanded=values[:, 4:7], speed=values[:, 7],
                 ferror=values[:, 8:12], vacuum=values[:, 12] != 0)



if __name__ == "__main__":
    main(sys.argv[1:])
