"""Run folders: one policy for the CLI and train() (names, new runs, resume, finished)."""

from __future__ import annotations

import json

import pytest

from itnn_mujoco.errors import CheckpointError, ConfigError
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.run_folder import (
    check_run_name,
    finished_summary,
    load_run,
    new_run_dir,
)
from itnn_mujoco.training.runner import RunSettings, train


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A finished 2-trial run of the two-link (no recording)."""
    task = load_task("two_link")
    run_dir = tmp_path_factory.mktemp("runs") / "a"
    train(task, task.controller, RunSettings(iterations=2, record=False), run_dir=run_dir)
    return task, run_dir


@pytest.mark.parametrize("name", ["", ".", "..", "a/b", "a\\b", "/abs"])
def test_a_run_name_is_one_folder_name(name):
    with pytest.raises(ConfigError, match=r"--name = .*: expected a folder name"):
        check_run_name(name)


def test_a_new_run_folder_is_checked_not_created(tmp_path, done):
    _, run_dir = done
    assert new_run_dir(tmp_path / "runs", "x") == tmp_path / "runs" / "x"
    assert not (tmp_path / "runs").exists()
    with pytest.raises(ConfigError, match=r"--name = 'a': expected a new run name .* --resume"):
        new_run_dir(run_dir.parent, "a")
    assert new_run_dir(run_dir.parent, "a", overwrite=True) == run_dir
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match="expected a folder for the run folders"):
        new_run_dir(tmp_path / "file", "x")
    with pytest.raises(ConfigError, match="is a file"):
        new_run_dir(tmp_path, "file")


def test_load_run_and_finished(done):
    task, run_dir = done
    run = load_run(run_dir)
    assert run.done == 2 and run.controller == "nn" and run.task.name == "two_link"
    assert run.config == task.controller and run.settings["iterations"] == 2
    assert finished_summary(run_dir, 2, run.done, True)["iterations"] == 2
    assert finished_summary(run_dir, 3, run.done, True) is None  # more to do
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_run(run_dir.parent / "nowhere")


def test_train_refuses_to_shorten_a_resumed_run_as_the_cli_does(done):
    """train(resume=True) asked for fewer trials than done is refused with the check the
    CLI's --iterations uses, and no file changes."""
    task, run_dir = done
    before = {p.name: p.read_bytes() for p in run_dir.iterdir()}
    with pytest.raises(ConfigError, match=r"settings.iterations = 1: expected at least the 2"):
        train(task, task.controller, RunSettings(iterations=1, record=False), run_dir=run_dir,
              resume=True)  # fmt: skip
    assert {p.name: p.read_bytes() for p in run_dir.iterdir()} == before
    assert json.loads((run_dir / "summary.json").read_text())["iterations"] == 2
