"""Property: the task-file loader either loads or raises the project's own error.

Whatever the input, arbitrary TOML-ish text, a shipped file with random edits,
an arbitrary nested mapping, or a valid task with one value replaced,
:func:`load_task` / :func:`task_from_mapping` return a :class:`TaskSpec` or
raise an :class:`~itnn_mujoco.errors.ItnnError` (which the command line turns
into one message and exit code 2), never anything else.
"""

from __future__ import annotations

import atexit
import datetime as dt
import shutil
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from itnn_mujoco.errors import ItnnError
from itnn_mujoco.testbed.task import TaskSpec, load_task, shipped_tasks, task_from_mapping

SETTINGS = settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,  # CI-stable: the same examples every run
)

SHIPPED = {name: path.read_text() for name, path in shipped_tasks().items()}
MAPPINGS = {name: tomllib.loads(text) for name, text in SHIPPED.items()}
KEYS = sorted(
    {
        "tau",
        "physics_step",
        "name",
        "robot",
        "kind",
        "model",
        "joints",
        "tool_site",
        "payload",
        "mass",
        "position",
        "place",
        "gripper",
        "waypoints",
        "offset",
        "duration",
        "hold",
        "controller",
        "c",
        "threshold",
        "segments",
        "omega",
        "omega_d",
        "basis",
        "disturbances",
        "sensor",
        "q_std",
        "torque",
        "std",
        "cutoff",
        "initial",
        "scheme",
    }
)

_DIR = Path(tempfile.mkdtemp(prefix="itnn-prop-"))
atexit.register(shutil.rmtree, _DIR, True)


def load_text(text: str | bytes) -> TaskSpec | None:
    path = _DIR / "task.toml"
    if isinstance(text, str):
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
    else:
        path.write_bytes(text)
    try:
        spec = load_task(path)
    except ItnnError:
        return None
    assert isinstance(spec, TaskSpec)
    return spec


def load_mapping(data: Any) -> TaskSpec | None:
    try:
        spec = task_from_mapping(data, source=_DIR / "task.toml")
    except ItnnError:
        return None
    assert isinstance(spec, TaskSpec)
    return spec


# -- strategies ---------------------------------------------------------------
# values that broke loaders before: huge integers, paths the OS refuses, NUL bytes
nasty = st.sampled_from(
    [
        10**400,
        -(10**400),
        float("nan"),
        float("inf"),
        -0.0,
        0,
        -1,
        True,
        "",
        "a" * 300,
        "/" * 5000,
        "~no_such_user_xyz/x.xml",
        "x\x00y",
        "\ud800",
        [],
        {},
        [[]],
        [{}],
    ]
)
scalars = st.one_of(
    st.booleans(),
    st.integers(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=30),
    st.sampled_from(["jaco", "mjcf", "two_link.xml", "tip", "paper", "lowpass"]),
    nasty,
    st.datetimes(),
    st.dates(),
    st.times(),
)
keys = st.one_of(st.sampled_from(KEYS), st.text(max_size=12))
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=5)),
    max_leaves=12,
)
mappings = st.dictionaries(keys, values, max_size=8)

TOKENS = [
    "tau",
    "=",
    " ",
    "\n",
    "0.01",
    "1e400",
    "-1",
    "nan",
    "inf",
    '"',
    "'",
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    ",",
    ".",
    "#",
    "[robot]",
    "[[waypoints]]",
    "[controller]",
    "[disturbances.torque]",
    'kind = "mjcf"',
    'model = "two_link.xml"',
    "offset = [0.45, 0.0, 0.25]",
    "true",
    "1979-05-27T07:32:00Z",
    "\\",
    "\x00",
    "a" * 300,
    '"~no_such_user_xyz/x"',
    "9" * 400,
    "é",
    "\ud800",
]
toml_ish = st.lists(st.sampled_from(TOKENS), max_size=40).map("".join)


@st.composite
def edited_shipped_text(draw: st.DrawFn) -> str:
    """A shipped task file with a few random character edits."""
    text = SHIPPED[draw(st.sampled_from(sorted(SHIPPED)))]
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        op = draw(st.sampled_from(["delete", "insert", "replace"]))
        piece = draw(st.one_of(st.sampled_from(TOKENS), st.text(max_size=3)))
        if op == "delete":
            text = text[:i] + text[i + draw(st.integers(1, 20)) :]
        elif op == "insert":
            text = text[:i] + piece + text[i:]
        else:
            text = text[:i] + piece + text[i + len(piece) :]
    return text


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for j, v in enumerate(node):
            out += _paths(v, (*prefix, j))
    return out


@st.composite
def mutated_task(draw: st.DrawFn) -> dict:
    """A valid shipped task as a mapping, with one value replaced, deleted or added."""
    import copy

    data = copy.deepcopy(MAPPINGS[draw(st.sampled_from(sorted(MAPPINGS)))])
    data.setdefault("disturbances", {"sensor": {"q_std": 0.0}, "torque": {"std": 0.0}})
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(_paths(data)))
        node = data
        for p in path[:-1]:
            node = node[p]
        op = draw(st.sampled_from(["replace", "delete", "add"]))
        if op == "replace":
            node[path[-1]] = draw(st.one_of(nasty, values))
        elif op == "delete":
            del node[path[-1]]
        elif isinstance(node, dict):
            node[draw(keys)] = draw(values)
        if not _paths(data):
            break
    return data


# -- properties ------------------------------------------------------------------
@SETTINGS
@given(toml_ish)
def test_any_toml_ish_text_loads_or_raises_itnn_error(text):
    load_text(text)


@SETTINGS
@given(edited_shipped_text())
def test_edited_shipped_files_load_or_raise_itnn_error(text):
    load_text(text)


@SETTINGS
@given(st.binary(max_size=200))
def test_any_bytes_load_or_raise_itnn_error(raw):
    load_text(raw)


@SETTINGS
@given(st.one_of(mappings, values))
def test_any_mapping_loads_or_raises_itnn_error(data):
    load_mapping(data)


@SETTINGS
@given(mutated_task())
def test_mutated_tasks_load_or_raise_itnn_error(data):
    load_mapping(data)


@pytest.mark.parametrize("name", sorted(MAPPINGS))
def test_the_unmutated_tasks_load(name):
    # the strategies start from valid tasks: a failure here is not the property's
    assert load_mapping(MAPPINGS[name]) is not None


NASTY = [
    10**400,
    float("nan"),
    float("inf"),
    -1,
    0,
    True,
    "",
    "a" * 300,
    "~no_such_user_xyz/x.xml",
    "x\x00y",
    [],
    {},
    [{}],
    dt.datetime(2020, 1, 1),
]


@pytest.mark.parametrize("name", sorted(MAPPINGS))
def test_every_leaf_replaced_by_every_nasty_value(name):
    """The exhaustive complement of the random mutations: each key, each bad value."""
    import copy

    base = MAPPINGS[name]
    for path in _paths(base):
        for bad in NASTY:
            data = copy.deepcopy(base)
            node = data
            for p in path[:-1]:
                node = node[p]
            node[path[-1]] = bad
            assert_refused_or_kept(data, path, bad)


# -- accepted means kept: a value the loader takes is the value that was written ----------
def _read_back(spec: TaskSpec) -> dict:
    """The loaded task as a mapping, with the controller table in full (not minimal)."""
    out = spec.to_mapping()
    out["controller"] = spec.controller.to_mapping()
    return out


def _same(written: Any, read: Any) -> bool:
    """``read`` is what ``written`` says (an int read as a float, a single number as a
    one-item list, a table with its unnamed keys filled in by their defaults)."""
    if isinstance(written, dict):
        return isinstance(read, dict) and all(
            k in read and _same(v, read[k]) for k, v in written.items()
        )
    if isinstance(written, list):
        return (
            isinstance(read, list | tuple)
            and len(read) == len(written)
            and all(_same(w, r) for w, r in zip(written, read, strict=True))
        )
    if isinstance(written, bool) or isinstance(read, bool):
        return type(written) is type(read) and written == read
    if isinstance(written, int | float):
        if isinstance(read, list | tuple) and len(read) == 1:
            read = read[0]
        return isinstance(read, int | float) and float(written) == float(read)
    return type(written) is type(read) and written == read


def assert_refused_or_kept(data: Any, path: tuple, written: Any) -> None:
    spec = load_mapping(data)
    if spec is None or path[-1] == "scheme":  # refused; a scheme's effect: test_cli
        return
    if path == ("name",) and written == "":  # documented: "default: the file name"
        assert spec.name == "task"
        return
    node: Any = _read_back(spec)
    for p in path:
        if isinstance(p, int):
            assert isinstance(node, list) and p < len(node), (path, written)
        else:
            assert isinstance(node, dict) and p in node, (path, written)
        node = node[p]
    assert _same(written, node), f"{'.'.join(map(str, path))} = {written!r} read as {node!r}"


@st.composite
def one_leaf_replaced(draw: st.DrawFn) -> tuple[dict, tuple, Any]:
    import copy

    data = copy.deepcopy(MAPPINGS[draw(st.sampled_from(sorted(MAPPINGS)))])
    path = draw(st.sampled_from(_paths(data)))
    value = draw(st.one_of(nasty, values))
    node = data
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return data, path, value


@SETTINGS
@given(one_leaf_replaced())
def test_a_replaced_value_is_refused_or_kept_as_written(case):
    data, path, value = case
    assert_refused_or_kept(data, path, value)
