"""The task-file schema as Markdown (``docs/tasks.md``), generated from the specs' fields."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from itnn_mujoco.schema import _type_name
from itnn_mujoco.testbed.disturbance import (
    InitialErrorSpec,
    PayloadChangeSpec,
    SensorNoiseSpec,
    TorqueDisturbanceSpec,
)
from itnn_mujoco.testbed.task import (
    GripperSpec,
    PayloadSpec,
    PlaceSpec,
    RobotSpec,
    TaskSpec,
    WaypointSpec,
)

__all__ = ["schema_markdown"]

_TABLES = (
    ("top level", TaskSpec),
    ("[robot]", RobotSpec),
    ("[payload]", PayloadSpec),
    ("[place]", PlaceSpec),
    ("[gripper]", GripperSpec),
    ("[[waypoints]] (one table per waypoint, in order)", WaypointSpec),
    ("[disturbances.sensor]", SensorNoiseSpec),
    ("[disturbances.torque]", TorqueDisturbanceSpec),
    ("[disturbances.initial]", InitialErrorSpec),
    ("[disturbances.payload]", PayloadChangeSpec),
)


def schema_markdown() -> str:
    """The task-file schema as Markdown tables (key, type, default, meaning), from the code."""
    lines = ["# Task files", "", *_HOW_TO.strip().splitlines(), ""]
    for title, cls in _TABLES:
        lines += [f"## {title}", "", "| key | type | default | meaning |", "|---|---|---|---|"]
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if not f.init:
                continue
            if f.default is not dataclasses.MISSING:
                default = "—" if f.default is None else f"`{_toml(f.default)}`"
            elif f.default_factory is not dataclasses.MISSING:
                default = "table"
            else:
                default = "**required**"
            kind = _doc_type(_type_name(hints[f.name]))
            text = f.metadata.get("doc", "").replace("|", "\\|")
            lines.append(f"| `{f.name}` | {kind} | {default} | {text} |")
        lines.append("")
    lines += [
        "## [controller]",
        "",
        "The controller settings: `itnn_mujoco.core.config.ControllerConfig`. "
        '`scheme = "paper"` starts from the paper\'s plain scheme (every departure off); '
        "the keys the table names apply on top of it, so a departure named here stays on "
        "(`--scheme` on the command line comes after the file: see the README).",
        "",
    ]
    return "\n".join(lines)


_HOW_TO = """
A task is one TOML file: the robot, the control period, the payload, its pick
and place positions, the tool waypoints with their timing and gripper states,
and the controller settings. To add one, copy a shipped task
(`itnn_mujoco/testbed/tasks/`, also `tasks/` at the top of the repository), change it,
and pass its path (`itnn train path/to/mine.toml`, `load_task("path/to/mine.toml")`);
a file saved beside the shipped ones is also found by its bare name. Every key
is validated: a mistake is reported with the file, the dotted key, the value
and what was expected. An unreachable waypoint or a move shorter than the
joint limits allow is reported the same way when the trajectory is planned.

The `[disturbances]` tables (all off by default) turn a task into a
robustness study: sensor noise, random torques, an initial-state error, a
payload mass other than the trained one (`itnn_mujoco.testbed.disturbance`).

Units: m, s, rad; `yaw` in degrees. This page is generated from the code
(`python -c "from itnn_mujoco.testbed.task_doc import schema_markdown; print(schema_markdown())"`).
"""


def _doc_type(name: str) -> str:
    name = name.replace("a list of a table", "an array of tables")
    name = name.replace("a list of a string", "a list of strings")
    name = name.replace("a list of 2 items", "[x, y]").replace("a list of 3 items", "[x, y, z]")
    return name.replace(" or none", " (optional)")


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)
