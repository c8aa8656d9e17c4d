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

``import hal`` in the script gives a module with LinuxCNC's names (``hal.component``,
``HAL_FLOAT``, ``hal.set_p``...) that act on the HAL that loaded it.
"""
from __future__ import annotations

import functools
import os
import runpy
import sys
import threading
import time
import traceback
import types
from typing import Dict, List, Optional

from .core import Hal, HalError

_real_sleep = time.sleep
_running: Dict[int, "UserComponent"] = {}  # thread ident -> the component it runs
# LinuxCNC's own user programs that deltakins has, run as scripts: name -> the script
BUILTIN = {"halsampler": os.path.join(os.path.dirname(os.path.abspath(__file__)), "halsampler.py")}


def current() -> Optional["UserComponent"]:
    """The user component whose script is running in this thread (None elsewhere)."""
    return _running.get(threading.get_ident())


def _sleep(seconds: float) -> None:
    """time.sleep: simulated in a user component's thread, real everywhere else."""
    user = _running.get(threading.get_ident())
    if user is None:
        _real_sleep(seconds)
    else:
        user._yield(seconds)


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
        self.wake_ns: Optional[int] = None  # when its sleep ends; None: not sleeping
        self.error: Optional[str] = None
        self.alive = False
        self._go, self._back = threading.Semaphore(0), threading.Semaphore(0)
        self._closing = False
        self._thread = threading.Thread(target=self._main, name=f"loadusr {self.name}",
                                        daemon=True)

    def start(self) -> None:
        """Run the script until it first sleeps (or ends)."""
        if time.sleep is not _sleep:
            time.sleep = _sleep
        self.alive = True
        saved = sys.modules.get("hal")
        sys.modules["hal"] = _hal_module(self.hal)  # for the script's `import hal`
        try:
            self._thread.start()
            self._back.acquire()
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
        self._back.acquire()
        self._raise()

    def close(self) -> None:
        """Stop it: its sleep raises KeyboardInterrupt (a script that goes on sleeping
        after that is left, asleep for good)."""
        if self.alive and self.wake_ns is not None:
            self._closing = True
            self.wake_ns = None
            self._go.release()
            if not self._back.acquire(timeout=5.0):
                self.alive = False
        self.alive = False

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
        except (SystemExit, KeyboardInterrupt) as e:
            code = getattr(e, "code", 0)
            if code not in (None, 0) and not self._closing:
                self.error = f"exited with status {code}"
        except BaseException as e:  # the script's own failure, reported by the HAL
            frame = traceback.extract_tb(e.__traceback__)[-1]
            self.error = f"{type(e).__name__}: {e} (at {frame.filename}:{frame.lineno})"
        finally:
            sys.argv = argv
            _running.pop(threading.get_ident(), None)
            self.alive = False
            self.wake_ns = None
            self._back.release()

    def _yield(self, seconds: float) -> None:
        if self._closing:
            raise KeyboardInterrupt
        self.wake_ns = self.hal.time_ns + max(int(round(float(seconds) * 1e9)), 1)
        self._back.release()
        self._go.acquire()
        if self._closing:
            raise KeyboardInterrupt

    def _raise(self) -> None:
        if self.error is not None:
            error, self.error = self.error, None
            raise HalError(f"user component '{self.name}' ({self.path}): {error}")


def loadusr(hal: Hal, args: List[str], base_dir: str = ".", out=None) -> Optional[UserComponent]:
    """``loadusr [-W] [-Wn NAME] [-w] [-i] PROGRAM ARGS``: PROGRAM a Python script
    (FILE.py, or python/python3 FILE.py), found beside the .hal file or on PATH, or
    one of LinuxCNC's programs in BUILTIN (halsampler).  -W and -Wn wait until the
    component is ready; -w waits until the script ends.  ``out`` is where the script's
    print-like output goes (halcmd's)."""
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
    hal.users.append(user)
    user.start()
    if wait_ready and not (user.name in hal.components and hal.components[user.name].is_ready):
        raise HalError(f"loadusr: waiting for component '{user.name}' failed: the script "
                       + ("ended" if not user.alive else "slept") + " before it was ready")
    if wait_end:
        while user.alive and user.wake_ns is not None:
            hal.advance((user.wake_ns - hal.time_ns) * 1e-9)
    return user


def _module_file(module: str) -> Optional[str]:
    import importlib.util
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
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
