"""Controllers from outside the package: a plugin installed into the test's environment
(an entry point, no network) and import paths run through ``itnn train``, ``itnn compare``,
``itnn eval`` and a ``suite-short`` sweep, and bad names fail in one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from itnn_mujoco.cli import main
from itnn_mujoco.controllers import registry

PLUGIN = '''
"""A plugin controller: PD + gravity from the plant's model, written on the protocol."""
import dataclasses
import numpy as np


@dataclasses.dataclass
class Report:
    iteration: int
    horizon: int
    reached: int
    stopped: bool = False
    events: tuple = ()
    n_updated: int = 0


class HoldPD:
    def __init__(self, env, omega=40.0):
        self.q_d, self.qd_d = env.trajectory.q, env.trajectory.qd
        self.n = self.q_d.shape[1]
        self.model = env.model_access()
        m = self.model.joint_inertia()
        self.kp, self.kd = omega**2 * m, 2 * omega * m
        self.omega = omega
        self.iteration = 0
        self.reached = 0

    def start_trial(self):
        return self.q_d.shape[0] - 1

    def act(self, k, x):
        q, qd = x[: self.n], x[self.n :]
        return self.model.gravity(q) + self.kp * (self.q_d[k] - q) + self.kd * (self.qd_d[k] - qd)

    def observe(self, k, u, x_next):
        self.reached = k + 1
        return False

    def end_trial(self, *, learn=True, reached=None):
        report = Report(self.iteration, self.q_d.shape[0] - 1, self.reached)
        self.iteration += learn  # a trial run (learn=False: a frozen evaluation)
        return report

    def gains(self):
        return {"omega": self.omega}


def make(env, omega=40.0):
    return HoldPD(env, omega)


make.label = "plugin hold-PD"
make.knows = "g(q), diag M"
make.learns = False


def not_a_controller(env):
    return 42
'''


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    """The package ``itnn_test_plugin`` with its dist-info (entry point ``plug_pd``) on
    sys.path: how importlib.metadata finds an installed package's entry points."""
    site = tmp_path_factory.mktemp("site")
    (site / "itnn_test_plugin").mkdir()
    (site / "itnn_test_plugin" / "__init__.py").write_text(textwrap.dedent(PLUGIN))
    info = site / "itnn_test_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: itnn-test-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[itnn_mujoco.controllers]\nplug_pd = itnn_test_plugin:make\n"
        "plug_bad = itnn_test_plugin:not_a_controller\nplug_gone = itnn_test_plugin:nothing\n"
    )
    sys.path.insert(0, str(site))
    registry._resolve_plugin.cache_clear()
    yield site
    sys.path.remove(str(site))
    sys.modules.pop("itnn_test_plugin", None)
    registry._resolve_plugin.cache_clear()


def test_the_entry_point_is_found_and_described(plugin):
    assert "plug_pd" in registry.installed()
    kind = registry.resolve("plug_pd")
    assert kind.label == "plugin hold-PD" and not kind.learns and not kind.takes_config
    assert "itnn-test-plugin" in kind.source and kind.origin.endswith("__init__.py")
    assert registry.resolve("itnn_test_plugin:make").factory is kind.factory


def test_train_eval_and_compare_with_the_plugin(plugin, tmp_path, capsys):
    argv = ["train", "two_link", "--iterations", "3", "--quiet", "--no-record"]
    assert main([*argv, "--controller", "plug_pd", "--runs", str(tmp_path), "--name", "p"]) == 0
    summary = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert summary["controller"] == "plug_pd" and summary["controller_label"] == "plugin hold-PD"
    assert summary["config"] == {"omega": 40.0} and summary["final_full_horizon"]
    capsys.readouterr()
    assert main(["eval", str(tmp_path / "p"), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["rms_joint_error"] == summary["final_eval"]["rms_joint_error"]

    out = tmp_path / "cmp"
    keys = "nn_tuned,plug_pd,itnn_test_plugin:make"
    assert (
        main(
            [
                "compare",
                "two_link",
                "--iterations",
                "3",
                "--controllers",
                keys,
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    table = (out / "comparison.md").read_text()
    assert table.count("| plugin hold-PD |") == 2 and "| NN, law (25), tuned |" in table
    doc = json.loads((out / "comparison.json").read_text())
    assert "plug_pd" in json.dumps(doc)


def test_a_suite_short_sweep_names_the_plugin_in_its_rows(plugin, tmp_path, capsys):
    import pandas as pd

    argv = ["sweep", "suite-short", "--controller", "plug_pd", "--workers", "1"]
    assert main([*argv, "--iterations", "2", "--root", str(tmp_path), "--quiet"]) == 0
    table = pd.read_csv(tmp_path / "suite-short+plug_pd-i2" / "table.csv")
    mine = table[table["controller"] == "plug_pd"]
    assert len(mine) == 2 and set(mine["case"]) == {"two_link", "jaco_variants"}
    assert (mine["status"] == "ok").all() and mine["cell"].str.contains("-plug_pd-s0").all()
    assert {"tuned", "paper", "computed_torque"} <= set(table["controller"])
    summary = (tmp_path / "suite-short+plug_pd-i2" / "summary.md").read_text()
    assert "plug_pd" in summary


@pytest.mark.parametrize(
    ("value", "text"),
    [
        ("nope", "controller = 'nope': expected one of nn, law11,"),
        ("no_such_pkg.mod:make", "expected an importable module 'no_such_pkg.mod'"),
        ("itnn_test_plugin:nothing", "expected a factory 'nothing' in itnn_test_plugin"),
        ("plug_gone", "expected an entry point that loads (itnn_mujoco.controllers: plug_gone"),
        ("plug_bad", "expected a factory returning a Controller"),
        ("examples/none.py:make", "expected an existing Python file"),
    ],
)
def test_bad_controller_names_are_one_line_errors(plugin, tmp_path, capsys, value, text):
    argv = ["train", "two_link", "--iterations", "1", "--quiet", "--no-record"]
    code = main([*argv, "--controller", value, "--runs", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and text in err and "\n" not in err and value in err
    assert not any(tmp_path.iterdir())  # nothing left behind


def test_a_plugin_gain_it_does_not_take_is_refused(plugin):
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.testbed.task import load_task

    task = load_task("two_link")
    env = make_environment(task)
    with pytest.raises(registry.ConfigError, match="gains its factory takes"):
        registry.build("plug_pd", env, task.controller, zeta=2.0)


def test_a_fresh_itnn_process_finds_the_installed_entry_point(plugin, tmp_path):
    """The console script in a new interpreter (the dist-info on its PYTHONPATH, HOME empty):
    importlib.metadata finds the entry point without anything done in this process."""
    itnn = Path(sys.executable).with_name("itnn")
    env = dict(os.environ, PYTHONPATH=str(plugin), HOME=str(tmp_path / "home"))
    argv = [str(itnn), "train", "two_link", "--controller", "plug_pd", "--iterations", "2"]
    argv += ["--quiet", "--no-record", "--runs", str(tmp_path), "--name", "sub"]
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "sub" / "summary.json").read_text())
    assert summary["controller"] == "plug_pd" and summary["iterations"] == 2


def test_a_plugin_that_does_not_count_its_trials_stops_in_one_line(tmp_path, capsys):
    """end_trial(learn=True) must add 1 to iteration: one that does not would run forever."""
    body = PLUGIN.replace("self.iteration += learn", "pass")
    (tmp_path / "frozen.py").write_text(textwrap.dedent(body))
    argv = ["train", "two_link", "--iterations", "2", "--quiet", "--no-record"]
    code = main([*argv, "--controller", f"{tmp_path / 'frozen.py'}:make", "--runs", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert "iteration 0 after trial 0" in err[0] and "end_trial(learn=True) adds 1" in err[0]
