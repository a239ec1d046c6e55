"""Task files: shipped tasks load from anywhere, bad keys are refused with a clear message."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.errors import ConfigError
from itnn_mujoco.testbed.task import (
    TASKS_DIR,
    TaskSpec,
    default_task_path,
    load_task,
    shipped_tasks,
    task_from_mapping,
)

REPO = Path(__file__).resolve().parents[2]


def write(tmp_path: Path, text: str, name: str = "mine.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


TWO_LINK = """
tau = 0.01
[robot]
kind = "mjcf"
model = "two_link.xml"
joints = ["shoulder", "elbow"]
tool_site = "tip"
orientation = "free"
[[waypoints]]
offset = [0.45, 0.0, 0.25]
[[waypoints]]
offset = [0.6, 0.0, 0.7]
"""


def test_shipped_tasks_are_found_from_any_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert {"jaco_pick_place", "two_link"} <= set(shipped_tasks())
    assert default_task_path().is_file()
    spec = load_task()
    assert spec.name == "jaco_pick_place"
    assert spec.robot.kind == "jaco"
    assert spec.source == default_task_path()
    assert load_task("two_link").robot.kind == "mjcf"


def test_top_level_tasks_folder_is_the_shipped_one():
    assert (REPO / "tasks" / "jaco_pick_place.toml").resolve() == default_task_path().resolve()
    assert (REPO / "models" / "two_link.xml").is_file()


@pytest.mark.parametrize("name", sorted(shipped_tasks()))
def test_every_shipped_task_is_valid(name):
    spec = load_task(name)
    assert isinstance(spec, TaskSpec)
    assert isinstance(spec.controller, ControllerConfig)
    assert spec.substeps * spec.physics_step == pytest.approx(spec.tau)
    assert spec.description


def test_default_task_values():
    spec = load_task()
    assert spec.tau == 0.01 and spec.physics_step == 0.002 and spec.substeps == 5
    assert spec.payload is not None and spec.payload.size == 0.04 and spec.payload.mass == 0.3
    assert spec.gripper is not None and spec.gripper.kp == 10.0 and spec.gripper.force == 1.0
    assert [w.gripper for w in spec.waypoints if w.gripper] == ["open", "closed", "open"]


def test_model_path_resolves_relative_to_the_task_file(tmp_path):
    model = (TASKS_DIR.parent / "models" / "two_link.xml").read_text()
    (tmp_path / "arm.xml").write_text(model)
    spec = load_task(write(tmp_path, TWO_LINK.replace("two_link.xml", "arm.xml")))
    assert Path(spec.robot.model) == (tmp_path / "arm.xml").resolve()


def test_round_trip_through_a_mapping():
    spec = load_task()
    again = task_from_mapping(spec.to_mapping(), source=spec.source)
    assert again == spec


def test_tau_not_a_multiple_of_the_physics_step(tmp_path):
    p = write(tmp_path, TWO_LINK.replace("tau = 0.01", "tau = 0.015\nphysics_step = 0.002"))
    with pytest.raises(ConfigError) as exc:
        load_task(p)
    assert str(exc.value) == f"{p}: tau = 0.015: expected a multiple of physics_step = 0.002 s"


def test_missing_model_file(tmp_path):
    p = write(tmp_path, TWO_LINK.replace("two_link.xml", "no_such_arm.xml"))
    with pytest.raises(ConfigError) as exc:
        load_task(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: robot.model = 'no_such_arm.xml': expected an existing MJCF file")
    assert str(tmp_path / "no_such_arm.xml") in msg
    assert "two_link.xml" in msg  # lists the shipped models


@pytest.mark.parametrize(
    "change,message",
    [
        (("offset = [0.6, 0.0, 0.7]", "offset = [0.6, 0.0]"), "waypoints[1].offset = [0.6, 0.0]"),
        (
            ("offset = [0.6, 0.0, 0.7]", "offset = [0.6, 0.0, 0.7]\ndurration = 1"),
            "waypoints[1].durration = 1: expected one of the keys: at, duration,",
        ),
        (
            ("offset = [0.6, 0.0, 0.7]", "offset = [0.6, 0.0, 0.7]\nduration = -1"),
            "waypoints[1].duration = -1.0: expected a positive duration (s)",
        ),
        (
            ("offset = [0.45, 0.0, 0.25]", "offset = [0.45, 0.0, 0.25]\nduration = 1"),
            "waypoints[0].duration = 1.0: expected no duration: the first waypoint is the start",
        ),
        (
            ("offset = [0.6, 0.0, 0.7]", 'offset = [0.6, 0.0, 0.7]\nat = "pick"'),
            "waypoints[1].at = 'pick': expected 'world' or 'place': there is no [payload]",
        ),
        (
            ("offset = [0.6, 0.0, 0.7]", 'offset = [0.6, 0.0, 0.7]\ngripper = "closed"'),
            "waypoints[1].gripper = 'closed': expected no gripper state: the robot has no hand",
        ),
        (('kind = "mjcf"', 'kind = "ur5"'), "robot.kind = 'ur5': expected one of 'jaco', 'mjcf'"),
        (('tool_site = "tip"', ""), "robot.tool_site = '': expected a site name"),
        (("tau = 0.01", "tau = 0"), "tau = 0.0: expected a positive period (s)"),
        (("tau = 0.01", ""), "tau is missing: expected a number"),
        (("tau = 0.01", "tau = 0.01\n[controller]\nc = 1.5"), "controller.c = 1.5"),
        (("tau = 0.01", "tau = 0.01\ncolour = 1"), "colour = 1: expected one of the keys:"),
        (
            ("tau = 0.01", "tau = 0.01\n[controller]\ngain = [0, 150]"),
            "controller.gain = [0.0, 150.0]: expected |tau K| < 1: gains below 1/tau = 100 in",
        ),
        (("tau = 0.01", "tau = 1" + "0" * 400), "tau = 1000000000000000000000000000000000000"),
        (("tau = 0.01", "tau = 1" + "0" * 400), "...: expected a finite number"),
        (("two_link.xml", "a" * 300), "robot.model = 'aaaa"),
        (("two_link.xml", "~no_such_user_xyz/arm.xml"), "the ~user in it is unknown"),
        (
            ("tau = 0.01", "tau = 0.01\n[payload]\nmass = -1\nposition = [0.4, 0.1]"),
            "payload.mass = -1.0: expected a mass in (0, 2] kg",
        ),
    ],
)
def test_bad_keys_are_refused_naming_file_key_and_expectation(tmp_path, change, message):
    p = write(tmp_path, TWO_LINK.replace(*change, 1))
    with pytest.raises(ConfigError) as exc:
        load_task(p)
    assert str(exc.value).startswith(f"{p}: ")
    assert message in str(exc.value)


def test_gripper_needs_time_to_close(tmp_path):
    text = default_task_path().read_text().replace("hold = 0.6", "hold = 0.1", 1)
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_task(p)
    assert (
        "waypoints[1].hold = 0.1: expected a hold ≥ gripper.ramp = 0.4 s where the gripper changes"
        in str(exc.value)
    )


def test_unknown_task_name_lists_the_shipped_ones():
    with pytest.raises(ConfigError) as exc:
        load_task("jaco_pick_and_juggle")
    assert "jaco_pick_place" in str(exc.value) and "two_link" in str(exc.value)


@pytest.mark.parametrize(
    "text,message",
    [
        ("tau = = 1", "line 1 = 'tau = = 1': expected valid TOML (invalid value at column 7)"),
        (
            TWO_LINK.replace("tool_site = ", "tool_site ", 1),
            "line 7 = 'tool_site \"tip\"': expected valid TOML (expected '=' after a key",
        ),
        (
            TWO_LINK + "[robot]\n",
            "line 13 = '[robot]': expected valid TOML (cannot declare ('robot',) twice",
        ),
        ('name = "open', "line 1 = 'name = \"open': expected valid TOML (unterminated string"),
    ],
)
def test_toml_syntax_error_names_file_and_line(tmp_path, text, message):
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_task(p)
    assert str(exc.value).startswith(f"{p}: {message}")


def test_file_that_is_not_utf8(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes(b'tau = 0.01\nname = "caf\xe9"\n')
    with pytest.raises(ConfigError) as exc:
        load_task(p)
    assert str(exc.value).startswith(f"{p}: line 2 = ")
    assert "expected UTF-8 text" in str(exc.value)


def test_missing_task_file_and_folder(tmp_path):
    with pytest.raises(ConfigError) as exc:
        load_task(tmp_path / "nowhere.toml")
    assert str(exc.value).startswith(f"task = '{tmp_path / 'nowhere.toml'}': expected an existing")
    with pytest.raises(ConfigError) as exc:
        load_task(tmp_path)
    assert "expected a task file (TOML), not a folder" in str(exc.value)
    with pytest.raises(ConfigError) as exc:
        load_task("~no_such_user_xyz/task.toml")
    assert "the ~user in it is unknown" in str(exc.value)


def test_negative_payload_mass_and_omega_d_not_below_omega(tmp_path):
    text = default_task_path().read_text()
    p = write(tmp_path, text.replace("mass = 0.3", "mass = -0.3", 1))
    with pytest.raises(ConfigError) as exc:
        load_task(p)
    assert str(exc.value) == f"{p}: payload.mass = -0.3: expected a mass in (0, 2] kg"
    p = write(tmp_path, TWO_LINK + "[controller.segments]\nomega = 0.1\nomega_d = 0.1\n")
    with pytest.raises(ConfigError) as exc:
        load_task(p)
    assert str(exc.value) == (
        f"{p}: controller.segments.omega_d = 0.1: expected a number in (0, omega = 0.1)"
    )


def test_mapping_that_is_not_a_table():
    with pytest.raises(ConfigError) as exc:
        task_from_mapping([1, 2], source="x.toml")  # type: ignore[arg-type]
    assert str(exc.value) == "x.toml: <top> = [1, 2]: expected a table"


# -- [disturbances] ------------------------------------------------------------
def test_disturbances_default_off_and_round_trip(tmp_path):
    spec = load_task("two_link")
    assert not spec.disturbances.active
    text = TWO_LINK + (
        "[disturbances.sensor]\nq_std = 0.001\nqd_std = [0.01, 0.02]\n"
        '[disturbances.torque]\nstd = 0.5\nkind = "lowpass"\ncutoff = 2.0\n'
        "[disturbances.initial]\nstd = 0.01\noffset = [0.02, -0.01]\n"
    )
    spec = load_task(write(tmp_path, text))
    d = spec.disturbances
    assert d.active and d.sensor.q_std == (0.001,) and d.sensor.qd_std == (0.01, 0.02)
    assert d.torque.kind == "lowpass" and d.torque.cutoff == 2.0
    assert d.initial.offset == (0.02, -0.01) and not d.payload.active
    assert task_from_mapping(spec.to_mapping(), source=spec.source) == spec


def test_payload_change_round_trip():
    spec = load_task()
    data = spec.to_mapping()
    data["disturbances"] = {"payload": {"mass": 0.6, "from_iteration": 40, "eval_mass": 1.0}}
    again = task_from_mapping(data, source=spec.source)
    p = again.disturbances.payload
    assert (p.mass, p.from_iteration, p.eval_mass) == (0.6, 40, 1.0)
    assert task_from_mapping(again.to_mapping(), source=spec.source) == again


@pytest.mark.parametrize(
    "table,message",
    [
        ("[disturbances.sensor]\nq_std = -0.1", "disturbances.sensor.q_std = (-0.1,): expected"),
        (
            "[disturbances.sensor]\nq_std = [0.1, 0.1, 0.1]",
            "disturbances.sensor.q_std = [0.1, 0.1, 0.1]: expected one value or 2 (one per "
            "controlled joint)",
        ),
        ("[disturbances.sensor]\nnoise = 1", "disturbances.sensor.noise = 1: expected one of"),
        ("[disturbances.torque]\nstd = 'big'", "disturbances.torque.std = 'big': expected a"),
        (
            "[disturbances.torque]\nkind = 'pink'",
            "disturbances.torque.kind = 'pink': expected one of 'white', 'lowpass', 'constant'",
        ),
        (
            "[disturbances.torque]\ncutoff = 60.0",
            "disturbances.torque.cutoff = 60.0: expected a frequency below 1/(2 tau) = 50 Hz",
        ),
        ("[disturbances.torque]\ncutoff = 0", "disturbances.torque.cutoff = 0.0: expected a pos"),
        (
            "[disturbances.initial]\noffset = 1.0",
            "disturbances.initial.offset = (1.0,): expected offsets within ±0.5 rad",
        ),
        (
            "[disturbances.payload]\nmass = 0.5",
            "disturbances.payload = 'table': expected a [payload] table as well",
        ),
        ("[disturbances]\nwind = 3", "disturbances.wind = 3: expected one of the keys: initial,"),
        ("disturbances = 3", "disturbances = 3: expected a table"),
    ],
)
def test_bad_disturbances_are_refused(tmp_path, table, message):
    # a top-level key goes before the first table
    text = TWO_LINK + table + "\n" if table.startswith("[") else table + "\n" + TWO_LINK
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_task(p)
    assert str(exc.value).startswith(f"{p}: {message}")


@pytest.mark.parametrize(
    "payload,message",
    [
        ({"mass": -1.0}, "disturbances.payload.mass = -1.0: expected a mass in (0, 2] kg"),
        ({"eval_mass": 0}, "disturbances.payload.eval_mass = 0.0: expected a mass in (0, 2] kg"),
        ({"from_iteration": -1}, "disturbances.payload.from_iteration = -1: expected an integer"),
        ({"from_iteration": 1.5}, "disturbances.payload.from_iteration = 1.5: expected an integer"),
    ],
)
def test_bad_payload_change_is_refused(payload, message):
    spec = load_task()
    data = spec.to_mapping()
    data["disturbances"] = {"payload": payload}
    with pytest.raises(ConfigError) as exc:
        task_from_mapping(data, source=spec.source)
    assert str(exc.value).startswith(f"{spec.source}: {message}")


def test_shipped_files_are_plain_toml():
    for path in shipped_tasks().values():
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
        assert "controller" in data, f"{path.name}: every shipped task has a [controller] table"


def test_docs_tasks_md_is_the_generated_schema():
    from itnn_mujoco.testbed.task_doc import schema_markdown

    text = (REPO / "docs" / "tasks.md").read_text()
    assert text == schema_markdown(), "regenerate docs/tasks.md from task_doc.schema_markdown()"
    for key in ("`tau`", "`offset`", "`gripper`", "`max_velocity`", "[controller]"):
        assert key in text
