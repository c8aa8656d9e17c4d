"""The adversarial suites' harness: the ``deltakins`` command as a user runs it, in a
subprocess with a wall-clock timeout (a hang fails the test, it does not hang the
suite) and an address-space limit (a memory blow-up fails it too), and the checks
every hostile case shares: no traceback, the exit status, the inputs untouched."""
from __future__ import annotations

import hashlib
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path
from typing import Dict, Iterable

from . import ROOT
SIM = ROOT / "configs" / "sim.ini"
PARPORT = ROOT / "configs" / "parport.ini"
MEMORY = 3 * 2**30  # bytes of address space a command may take


def _limits(memory: int):
    def apply():
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        # SIGINT as a terminal gives it, whatever the suite was started from (a shell's
        # background job has it ignored, and Python then keeps it ignored)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    return apply


def deltakins(*args, timeout: float = 60.0, memory: int = MEMORY, cwd=None,
              env: Dict[str, str] = None) -> subprocess.CompletedProcess:
    """Run ``deltakins ARGS``; fails on a timeout and on a traceback in its output."""
    full_env = dict(os.environ, **(env or {}))
    p = subprocess.run([sys.executable, "-m", "deltakins", *map(str, args)], capture_output=True,
                       text=True, timeout=timeout, preexec_fn=_limits(memory), cwd=cwd, env=full_env)
    assert "Traceback" not in p.stderr + p.stdout, p.stderr[-3000:]
    return p


def start(*args, memory: int = MEMORY, cwd=None) -> subprocess.Popen:
    """``deltakins ARGS`` started, not waited for (signals mid-run)."""
    return subprocess.Popen([sys.executable, "-m", "deltakins", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_limits(memory), cwd=cwd)


def digests(paths: Iterable) -> Dict[str, str]:
    """Each file's SHA-256 (None where there is none): taken before and after a command,
    to show that it wrote over none of its inputs."""
    out = {}
    for p in paths:
        p = Path(p)
        out[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest() if p.exists() else None
    return out


def expect(p: subprocess.CompletedProcess, status: int, *fragments: str) -> None:
    """The exit status, and each fragment in stderr (or stdout)."""
    text = p.stderr + p.stdout
    assert p.returncode == status, f"exit {p.returncode}, wanted {status}:\n{text[-3000:]}"
    for f in fragments:
        assert f in text, f"{f!r} not in:\n{text[-3000:]}"


def program(folder: Path, text: str, name: str = "p.ngc") -> Path:
    path = Path(folder) / name
    path.write_text(text)
    return path


def config(folder: Path, changes: Dict[str, Dict[str, str]] = None, base: Path = SIM,
           extra: str = "", name: str = "m.ini") -> Path:
    """A copy of ``base`` with keys replaced ({section: {key: value}}, a value of None
    removes the key) and ``extra`` text appended; its HAL files copied beside it."""
    import shutil

    changes = {s: dict(k) for s, k in (changes or {}).items()}
    out, section = [], None
    for line in base.read_text().splitlines():
        stripped = line.strip()
        if stripped.startswith("[") and stripped.endswith("]"):
            if section in changes:
                out += [f"{k} = {v}" for k, v in changes.pop(section).items() if v is not None]
            section = stripped[1:-1]
        elif section in changes and "=" in stripped and not stripped.startswith("#"):
            key = stripped.split("=", 1)[0].strip()
            if key in changes[section]:
                value = changes[section].pop(key)
                if value is not None:
                    out.append(f"{key} = {value}")
                continue
        out.append(line)
    if section in changes:
        out += [f"{k} = {v}" for k, v in changes.pop(section).items() if v is not None]
    for s, keys in changes.items():
        out += [f"[{s}]"] + [f"{k} = {v}" for k, v in keys.items() if v is not None]
    path = Path(folder) / name
    path.write_text("\n".join(out) + "\n" + extra)
    for hal in (ROOT / "hal").glob("*.hal"):
        if not (Path(folder) / hal.name).exists():
            shutil.copy(hal, folder)
    return path
