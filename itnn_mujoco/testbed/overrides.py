"""``--set KEY=VALUE`` overrides of a task, validated like the task file.

Used by ``itnn train --set`` and by sweep specs' overrides
(:mod:`itnn_mujoco.studies.sweep`): ``controller.c=0.4``,
``waypoints[1].hold=0.2`` (an index into an array of tables); the value is
read as TOML (a bare word that is not TOML stays a string).
"""

from __future__ import annotations

import re
import tomllib
from typing import Any

from itnn_mujoco.errors import ConfigError
from itnn_mujoco.testbed.task import task_from_mapping

__all__ = ["apply_overrides"]


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


_KEY_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def _key_steps(key: str, value: str) -> list[str | int]:
    """``waypoints[1].hold`` → ``["waypoints", 1, "hold"]``."""
    steps: list[str | int] = []
    for part in key.split("."):
        m = _KEY_PART.match(part.strip())
        if m is None:
            raise ConfigError(
                f"--set {key}", value, "KEY=VALUE with a KEY like controller.c or waypoints[1].hold"
            )
        steps.append(m[1])
        steps += [int(i) for i in re.findall(r"\[(\d+)\]", m[2])]
    return steps


def apply_overrides(task: Any, overrides: list[str]) -> Any:
    """``key.sub=value`` overrides of a task (``waypoints[1].hold=0.2`` for an array of
    tables), validated like the task file."""
    if not overrides:
        return task
    data = task.to_mapping()
    given: dict[str, Any] = {}  # the controller keys this command line names, last one wins
    for item in overrides:
        if "=" not in item:
            raise ConfigError("--set", item, "KEY=VALUE, e.g. controller.c=0.4")
        key, value = item.split("=", 1)
        key, value = key.strip(), value.strip()
        steps = _key_steps(key, value)
        node: Any = data
        for j, step in enumerate(steps):
            last = j == len(steps) - 1
            if isinstance(step, int):
                if not isinstance(node, list):
                    raise ConfigError(f"--set {key}", value, "an index only into an array")
                if step >= len(node):
                    raise ConfigError(
                        f"--set {key}", value, f"an index below {len(node)} (the array's length)"
                    )
            elif not isinstance(node, dict):
                raise ConfigError(f"--set {key}", value, "a key inside a table")
            if last:
                node[step] = _parse_value(value)
                if steps[0] == "controller" and len(steps) == 2:
                    given[step] = node[step]
            elif isinstance(step, int):
                node = node[step]
            else:
                node = node.setdefault(step, {})
    src = f"{task.source} with --set {' '.join(overrides)}" if task.source else "--set"
    out = task_from_mapping(data, source=src)
    out.controller.refuse_inert_probe_settings(given, key="--set controller.{}")
    return out
