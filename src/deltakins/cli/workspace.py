"""``deltakins workspace`` and ``deltakins design`` (their bodies are in
deltakins.workspace)."""
from __future__ import annotations

from .common import _default_config, _metric_only


def cmd_workspace(args) -> int:
    from ..workspace.command import workspace_command

    return _metric_only(args, "workspace") or workspace_command(args, _default_config)


def cmd_design(args) -> int:
    from ..workspace.design import design_command

    return _metric_only(args, "design") or design_command(args, _default_config)
