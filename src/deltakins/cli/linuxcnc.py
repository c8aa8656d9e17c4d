"""``deltakins linuxcnc install`` and ``linuxcnc config``: the kinematics module, a
LinuxCNC configuration of the robot."""
from __future__ import annotations

import os
import sys

from . import EXIT_BAD_INPUT, EXIT_OK
from .common import _default_config


def cmd_linuxcnc_install(args) -> int:
    from ..linuxcnc import BuildError, install

    try:
        path = install(args.dest)
    except BuildError as exc:
        print(f"deltakins linuxcnc install: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{path}: LinuxCNC's kinematics module deltakins ([KINS]KINEMATICS = deltakins)")
    return EXIT_OK


def cmd_linuxcnc_config(args) -> int:
    from ..linuxcnc import write_config

    config = args.config or str(_default_config())
    name = args.name or os.path.splitext(os.path.basename(config))[0]
    if not name or any(c in name for c in "/\\\0") or name.startswith("."):
        print(f"deltakins linuxcnc config: --name {name!r}: a file name, without a folder",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    from ..config import ConfigError
    from ..files import OutputError

    try:
        path = write_config(config, args.output, name)
    except (OutputError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise  # FILE:LINE: message, as every command says it
        print(f"deltakins linuxcnc config: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{path}: run it with linuxcnc {path} (deltakins.so installed: "
          "deltakins linuxcnc install)")
    return EXIT_OK
