"""User components: Python scripts loaded with ``loadusr``, written for LinuxCNC's
``hal`` module, run unchanged in simulated time.

A LinuxCNC user component is a process that makes a component, says ``ready()`` and
loops: read pins, write pins, ``time.sleep(dt)``.  Here the script runs in a Python
thread of its own, but never at the same time as the HAL: control passes back and
forth.  ``time.sleep(dt)`` in the script hands control to the HAL, which runs its
threads up to dt of simulated time later and then hands it back, so the script sees
the HAL advance by exactly what it slept, whatever the wall clock does, and every
run is the same.  When the HAL closes (the end of ``deltakins hal FILE``,
``unloadusr``), the script's sleep raises KeyboardInterrupt, as LinuxCNC's scripts
expect when they are stopped.

A script may not hold the HAL hostage:

* the shortest sleep lasts until the next tick of the HAL's fastest thread (with no
  thread, MIN_USER_SLEEP): a script that sleeps 0 in a loop lets simulated time pass
  (LinuxCNC's sleep 0 yields to the other processes), at a hand-over of control (some
  tens of us of wall clock) per tick of that thread, up to Hal.max_time;
* ``time.sleep`` of a negative, NaN or infinite time raises in the script what
  CPython's raises (ValueError, OverflowError; TypeError for what is not a number);
* a script that keeps control for more than ``Hal.user_timeout`` seconds of wall-clock
  time without sleeping (a busy loop, a blocking read) is stopped: an exception is
  raised in its thread (it cannot catch it as an Exception), the HAL reports the
  error naming it, and its thread ends, so the process can exit.  (A script stuck in
  one long C call that holds the GIL cannot be stopped from inside the process.)
* ``os._exit(N)`` and ``sys.exit(N)`` end the script, not deltakins: they are the
  component's error (``called os._exit(7)``, ``exited with status 7``).

Its errors are :class:`UserComponentError` (a HalError): ``HAL.hal:LINE: user
component 'NAME' (FILE.py): what (at FILE.py:LINE), at t = T s``: the .hal line that
loaded it (halcmd reports it there, whatever line was running when it failed: that
is the component's line, not the later ``loadusr -w sleep``'s), the script's own line
(not a library's under it), and the simulated time.  It is raised where the HAL
handed it control: the loadusr that started it, or the advance of simulated time
(``loadusr -w sleep``, a run's step) in which it failed.  An error as the HAL closes
is a fault (:meth:`Hal.faults`): there is no caller left to raise it to.

``import hal`` in the script gives a module with LinuxCNC's names (``hal.component``,
``HAL_FLOAT``, ``hal.set_p``...) that act on the HAL that loaded it.
"""
from __future__ import annotations

import ctypes
import functools
import operator
import os
import runpy
import sys
import threading
import time
import types
from typing import Dict, List, Optional

from .. import limits
from .core import Hal, HalError

_real_sleep = time.sleep
_real_exit = os._exit
_PID = os.getpid()  # os._exit is the script's only in this process (not in a fork's child)
_running: Dict[int, "UserComponent"] = {}  # thread ident -> the component it runs
# LinuxCNC's own user programs that deltakins has, run as scripts: name -> the script
BUILTIN = {"halsampler": os.path.join(os.path.dirname(os.path.abspath(__file__)), "halsampler.py")}
# the longest sleep CPython takes (its _PyTime_t counts int64 ns), a little short of it
_MAX_SLEEP = 2.0**63 * 1e-9 * 0.99
STOP_GRACE = 2.0  # s of wall clock a stopped script has to end once told to


class UserComponentError(HalError):
    """A user component's failure: ``str()`` is ``FILE:LINE: message`` with the
    FILE:LINE of its loadusr (``file``, ``line``; just ``message`` when it was not
    loaded from a file)."""

    def __init__(self, message: str, loaded_at: Optional[tuple] = None):
        self.message = message
        self.file, self.line = loaded_at if loaded_at is not None else (None, None)
        super().__init__(message if self.file is None else f"{self.file}:{self.line}: {message}")


class _Stopped(BaseException):
    """Raised in a script's thread to stop it (not an Exception: ``except Exception``
    in the script does not keep it going)."""


class _Exited(BaseException):
    """os._exit in a script: its end, with the status it asked for."""

    def __init__(self, code):
        super().__init__(code)
        self.code = code


def current() -> Optional["UserComponent"]:
    """The user component whose script is running in this thread (None elsewhere)."""
    return _running.get(threading.get_ident())


def _sleep(seconds: float) -> None:
    """time.sleep: simulated in a user component's thread, real everywhere else."""
    user = _running.get(threading.get_ident())
    if user is None:
        _real_sleep(seconds)
    else:
        user._yield(_sleep_length(seconds))


def _exit(code) -> None:
    """os._exit: a user component's end (its error) in its thread, the process's
    everywhere else."""
    user = _running.get(threading.get_ident())
    if user is None or os.getpid() != _PID:
        _real_exit(code)
    raise _Exited(code)


def _sleep_length(seconds) -> float:
    """seconds, as CPython's time.sleep takes them; for what it refuses, what it
    raises (it is called only with those: they raise before any sleep)."""
    if isinstance(seconds, float):
        value = float(seconds)
    else:
        try:
            value = operator.index(seconds)
        except TypeError:
            raise TypeError(f"'{type(seconds).__name__}' object cannot be interpreted as an "
                            "integer") from None
    if 0 <= value < _MAX_SLEEP:
        return float(value)
    if value != value or value < 0:
        _real_sleep(value)  # ValueError: negative, or NaN
    _real_sleep(float("inf") if isinstance(value, float) else 10**30)  # OverflowError
    raise OverflowError("sleep length too large")  # (a CPython that took it)


def _install() -> None:
    """time.sleep and os._exit of every thread routed here (once)."""
    if time.sleep is not _sleep:
        time.sleep = _sleep
    if os._exit is not _exit:
        os._exit = _exit


def _hal_module(hal: Hal) -> types.ModuleType:
    """What ``import hal`` gives a script: deltakins.hal's names, on ``hal``."""
    from .. import hal as package
    module = types.ModuleType("hal", "LinuxCNC's hal module, on a deltakins HAL")
    for name in package.__all__:
        module.__dict__[name] = getattr(package, name)
    for name in ("component", "new_sig", "connect", "disconnect", "get_value", "set_p",
                 "set_s", "component_exists", "pin_has_writer"):
        module.__dict__[name] = functools.partial(getattr(package, name), hal=hal)
    module.HalError = HalError
    # deltakins' own, not in LinuxCNC's module: what the run asks of its user components
    # (deltakins run's --rrd, --viewer, the INI) and the HAL itself (its samplers' FIFOs)
    module.run_options = hal.run_options
    module.runtime = hal
    return module


class UserComponent:
    """One ``loadusr`` script: its thread and its place in simulated time."""

    def __init__(self, hal: Hal, path: str, argv: List[str], name: Optional[str] = None,
                 out=None):
        self.hal, self.path = hal, path
        self.out = out if out is not None else print  # where it prints (halcmd's output)
        self.waited_for = False  # loadusr -w waits for it to end
        self.name = name or os.path.splitext(os.path.basename(path))[0]
        self.argv = [path] + list(argv)
        self.module: Optional[str] = None  # run as python3 -m MODULE
        self.loaded_at: Optional[tuple] = None  # (FILE, LINE) of its loadusr
        self.wake_ns: Optional[int] = None  # when its sleep ends; None: not sleeping
        self.error: Optional[str] = None
        self.alive = False
        self._go, self._back = threading.Semaphore(0), threading.Semaphore(0)
        self._closing = False
        self._stopped = False  # told to stop (its timeout): its own error no longer counts
        self._thread = threading.Thread(target=self._main, name=f"loadusr {self.name}",
                                        daemon=True)

    def start(self) -> None:
        """Run the script until it first sleeps (or ends)."""
        _install()
        self.alive = True
        saved = sys.modules.get("hal")
        sys.modules["hal"] = _hal_module(self.hal)  # for the script's `import hal`
        try:
            self._thread.start()
            self._wait()
        finally:
            if saved is None:
                sys.modules.pop("hal", None)
            else:
                sys.modules["hal"] = saved
        self._raise()

    def resume(self) -> None:
        """Its sleep is over (Hal.time_ns is its wake time): run it to its next sleep."""
        self.wake_ns = None
        self._go.release()
        self._wait()
        self._raise()

    def close(self) -> None:
        """Stop it: its sleep raises KeyboardInterrupt; what it then does wrong
        (an error, keeping control past the timeout) is a fault of the HAL."""
        if self.alive and self.wake_ns is not None:
            self._closing = True
            self.wake_ns = None
            self._go.release()
            self._wait()
        self.alive = False
        if self.error is not None:
            error, self.error = self.error, None
            self.hal.fault(str(self._error(error + " (as the HAL closed)")))

    # -- the HAL's side: waiting for it, stopping it ------------------------------------

    def _wait(self) -> None:
        """Until the script hands control back (it sleeps or ends), at most
        hal.user_timeout of wall clock: then it is stopped.  Interrupted (SIGINT), it
        is stopped too before the interrupt goes on."""
        timeout = self.hal.user_timeout
        try:
            if self._back.acquire(timeout=timeout if timeout is not None else -1):
                return
        except BaseException:
            self._stop()
            raise
        self._stop()
        self.error = (f"kept control for more than {timeout:g} s of wall-clock time without "
                      "sleeping: stopped")

    def _stop(self) -> None:
        """End its thread: _Stopped raised in it (again, should it swallow it) until it
        hands control back, for STOP_GRACE seconds; a thread that does not (blocked in
        a C call) is left behind, and may not come back into the HAL."""
        self._stopped = True
        self.wake_ns = None
        deadline = time.monotonic() + STOP_GRACE
        while True:
            ident = self._thread.ident
            if ident is not None and self._thread.is_alive():
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(ident),
                                                           ctypes.py_object(_Stopped))
            if self._back.acquire(timeout=0.05):
                break
            if time.monotonic() > deadline:
                break
        self.alive = False

    def _error(self, error: str) -> UserComponentError:
        return UserComponentError(f"user component '{self.name}' ({self.path}): {error}, at t = "
                                  f"{self.hal.time_ns * 1e-9:.3f} s", self.loaded_at)

    def _raise(self) -> None:
        if self.error is not None:
            error, self.error = self.error, None
            raise self._error(error)

    # -- in the script's thread ------------------------------------------------------

    def _main(self) -> None:
        _running[threading.get_ident()] = self
        argv = sys.argv
        try:
            sys.argv = self.argv
            if self.module is not None:  # python3 -m package.module: its imports as a package's
                runpy.run_module(self.module, run_name="__main__", alter_sys=False)
            else:
                runpy.run_path(self.path, run_name="__main__")
        except _Stopped:
            pass  # the HAL words it
        except _Exited as e:
            self._fail(f"called os._exit({e.code!r})")
        except (SystemExit, KeyboardInterrupt) as e:
            code = getattr(e, "code", 0)
            if code not in (None, 0) and not self._closing:
                self._fail(f"exited with status {code}" if isinstance(code, int)
                           else f"exited: {code}")
        except BaseException as e:  # the script's own failure, reported by the HAL
            self._fail(f"{type(e).__name__}: {e} (at {self._where(e)})")
        finally:
            sys.argv = argv
            _running.pop(threading.get_ident(), None)
            self.alive = False
            self.wake_ns = None
            self._back.release()

    def _fail(self, error: str) -> None:
        if not self._stopped:
            self.error = error

    def _where(self, e: BaseException) -> str:
        """FILE:LINE of the script's own line the error came from: the innermost frame
        of the script's file (a HalError raised by deltakins under the script's
        ``h["out"] = ...`` is the script's line), else the innermost frame."""
        if isinstance(e, SyntaxError) and e.filename:
            return f"{e.filename}:{e.lineno}"
        import traceback  # (only for a script's error: 48 kB of bytecode a run need not load)

        frames = traceback.extract_tb(e.__traceback__)
        mine = os.path.realpath(self.path)
        own = [f for f in frames if f.filename and os.path.realpath(f.filename) == mine]
        frame = (own or frames or [None])[-1]
        return f"{frame.filename}:{frame.lineno}" if frame is not None else self.path

    def _yield(self, seconds: float) -> None:
        if self._closing:
            raise KeyboardInterrupt
        if self._stopped:
            raise _Stopped
        self.wake_ns = self._wake_time(seconds)
        self._back.release()
        self._go.acquire()
        if self._stopped:
            raise _Stopped
        if self._closing:
            raise KeyboardInterrupt

    def _wake_time(self, seconds: float) -> int:
        """When a sleep of ``seconds`` from now ends: at the earliest the next tick of
        the fastest thread (with no thread, MIN_USER_SLEEP from now)."""
        now = self.hal.time_ns
        periods = [t.period for t in self.hal.threads.values()]
        soonest = ((now // min(periods) + 1) * min(periods) if periods
                   else now + int(round(limits.MIN_USER_SLEEP * 1e9)))
        return max(now + int(round(seconds * 1e9)), soonest)


def loadusr(hal: Hal, args: List[str], base_dir: str = ".", out=None,
            where: Optional[tuple] = None) -> Optional[UserComponent]:
    """``loadusr [-W] [-Wn NAME] [-w] [-i] PROGRAM ARGS``: PROGRAM a Python script
    (FILE.py, or python/python3 FILE.py), found beside the .hal file or on PATH, or
    one of LinuxCNC's programs in BUILTIN (halsampler) or NATIVE (io, a component
    without a script: returns None).  -W and -Wn wait until the
    component is ready; -w waits until the script ends (refused when it would sleep
    past Hal.max_time).  ``out`` is where the script's print-like output goes
    (halcmd's); ``where``: (FILE, LINE) of the loadusr, where its errors are."""
    wait_ready, wait_end, name = False, False, None
    words = list(args)
    while words and words[0].startswith("-"):
        flag = words.pop(0)
        if flag == "-W":
            wait_ready = True
        elif flag == "-Wn":
            if not words:
                raise HalError("loadusr -Wn needs a component name")
            wait_ready, name = True, words.pop(0)
        elif flag == "-w":
            wait_end = True
        elif flag != "-i":
            raise HalError(f"loadusr: unknown option '{flag}'")
    if words and os.path.basename(words[0]) in ("python", "python3"):
        words = words[1:]
    if not words:
        raise HalError("loadusr needs a program")
    if words[0] in NATIVE:
        _load_native(hal, words, name, wait_end)
        return None
    module = None
    if words[0] == "-m":  # python3 -m MODULE: a module of an installed package
        if len(words) < 2:
            raise HalError("loadusr python3 -m needs a module name")
        module, words = words[1], words[1:]
        path = _module_file(module)
        name = name or module.rsplit(".", 1)[-1]
    else:
        path = BUILTIN.get(words[0]) or _find(words[0], base_dir)
    if path is None:
        raise HalError(f"loadusr: no user component '{words[0]}' (a Python script: FILE.py, "
                       "or python3 -m MODULE)")
    user = UserComponent(hal, path, words[1:], name, out)
    user.module = module
    user.waited_for = wait_end
    user.loaded_at = where
    hal.users.append(user)
    user.start()
    if wait_ready and not (user.name in hal.components and hal.components[user.name].is_ready):
        raise HalError(f"loadusr: waiting for component '{user.name}' failed: the script "
                       + ("ended" if not user.alive else "slept") + " before it was ready")
    if wait_end:
        while user.alive and user.wake_ns is not None:
            limit = hal.max_time
            if limit is not None and user.wake_ns > limit * 1e9 + 0.5:
                raise HalError(f"loadusr -w: user component '{user.name}' sleeps until t = "
                               f"{user.wake_ns * 1e-9:.9g} s, beyond the limit of simulated "
                               f"time, {limit:g} s (Hal.max_time)")
            hal.advance_to(user.wake_ns)
    return user


def _io(hal: Hal, argv: List[str]):
    from . import iocontrol
    return iocontrol.loadusr(hal, argv)


def _pins_only(name: str, pins):
    """A LinuxCNC user program deltakins has as its component and pins only: a GUI's
    (its window is not deltakins' business), which a HAL file wires."""
    def make(hal: Hal, argv: List[str]):
        from .core import Component

        comp = Component(hal, name)
        for pin, kind, direction in pins:
            comp.newpin(pin, kind, direction)
        comp.ready()
        return comp
    return make


def _skipped(program: str, why: str):
    def make(hal: Hal, argv: List[str]):
        hal.notes.append(f"loadusr {program}: skipped ({why})")
    return make


_VISMACH = ("5axisgui", "hbmgui", "hexagui", "lineardelta", "maho600gui", "max5gui",
            "melfagui", "millturngui", "puma560gui", "pumagui", "scaragui",
            "xyzab-tdr-gui", "xyzac-trt-gui", "xyzbc-trt-gui")

# LinuxCNC's user programs that deltakins has as components in this process (no script
# of their own: nothing they do needs a loop): program -> (component name, maker(hal, argv));
# a component name of None: the program makes none here (it is skipped, with a note)
NATIVE = {
    "io": ("iocontrol", _io),
    # LinuxCNC's vismach model of a rotary delta (sim_rdelta.hal): its pins, the
    # joints and the geometry it is drawn with
    "rotarydelta": ("rotarydelta", _pins_only("rotarydelta", [
        (p, "float", "in") for p in ("joint0", "joint1", "joint2", "pfr", "tl", "sl", "fr")])),
    # AXIS' manual tool change dialog (axis_manualtoolchange.hal): its pins; deltakins
    # has no tool change (M6 is refused), so they stay as they are
    "hal_manualtoolchange": ("hal_manualtoolchange", _pins_only("hal_manualtoolchange", [
        ("number", "s32", "in"), ("change", "bit", "in"), ("change_button", "bit", "in"),
        ("changed", "bit", "out")])),
    "halui": (None, _skipped("halui", "LinuxCNC's GUI-side controls: deltakins runs the "
                             "program from its command line")),
    **{model: (None, _skipped(model, "a vismach model of another machine than a rotary delta"))
       for model in _VISMACH},
}


def _load_native(hal: Hal, words: List[str], name: Optional[str], wait_end: bool) -> None:
    component, maker = NATIVE[words[0]]
    if wait_end:
        raise HalError(f"loadusr -w {words[0]}: {words[0]} runs until the HAL closes, it "
                       "would never end")
    if name is not None and component is not None and name != component:
        raise HalError(f"loadusr -Wn {name} {words[0]}: {words[0]} makes the component "
                       f"'{component}', not '{name}'")
    maker(hal, words[1:])


def _module_file(module: str) -> Optional[str]:
    import importlib.util
    try:  # (imports the module's parent packages: a failing one is no module)
        spec = importlib.util.find_spec(module)
    except Exception:
        return None
    return spec.origin if spec is not None and spec.origin else None


def _find(program: str, base_dir: str) -> Optional[str]:
    candidates = [program] if os.path.isabs(program) else [os.path.join(base_dir, program), program]
    candidates += [os.path.join(d, program) for d in os.environ.get("PATH", "").split(os.pathsep)
                   if d and not os.path.isabs(program)]
    for c in candidates:
        if os.path.isfile(c) and (c.endswith(".py") or _is_python(c)):
            return os.path.abspath(c)
    return None


def _is_python(path: str) -> bool:
    try:
        with open(path, "rb") as f:
            first = f.readline(200)
    except OSError:
        return False
    return first.startswith(b"#!") and b"python" in first
