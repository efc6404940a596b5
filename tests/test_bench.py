"""``safesync bench`` and the closed-loop timing: structure of the result, never a speed target
(speed targets live in benchmarks/ and docs/performance.md)."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import numpy as np
import yaml

from safesync.benchmarking import time_scenario

ROOT = Path(__file__).resolve().parents[1]
app = importlib.import_module("safesync.cli.app")


def test_time_scenario_reports_consistent_numbers():
    timing = time_scenario(ROOT / "configs/planar_2dof_ellipse.yaml", ("simulation.duration=1",))
    assert timing.completed
    assert timing.dof == 2
    assert timing.simulated_s == 1.0
    assert timing.wall_s > 0 and timing.floor_s > 0 and timing.controller_step_us > 0
    assert timing.ratio == timing.wall_s / timing.floor_s
    assert timing.api_step_us > 0 and timing.api_reference_us > 0
    assert np.isnan(timing.supervisor_step_us)  # an ideal loop: no supervisor


def test_a_supervised_scenario_reports_its_supervisor_step():
    """A supervised config: the median of ``SafetySupervisor.step_into`` timed in its loop,
    one duration per control tick; no compiled controller step of an ideal loop."""
    from safesync.assembly.assembly import assemble, build_control_loop
    from safesync.settings import load_experiment
    from safesync.simulation.closed_loop import run_closed_loop
    from safesync.simulation.supervised_loop import SupervisedLoop

    path = ROOT / "configs/paper_planar2dof_tuned_channel.yaml"
    timing = time_scenario(path, ("simulation.duration=0.5",))
    assert timing.completed and timing.supervisor_step_us > 0
    assert np.isnan(timing.controller_step_us)
    config = load_experiment(path, ["simulation.duration=0.5"])
    parts = assemble(config)
    loop = build_control_loop(config, parts)
    assert isinstance(loop, SupervisedLoop)
    loop.step_durations_ns = durations = []
    run = run_closed_loop(parts.robot.plant, loop, parts.human, parts.initial_state,
                          parts.simulation)  # fmt: skip
    assert len(durations) == run.series["t"].shape[0] and min(durations) > 0


def test_the_public_api_replays_the_run_it_times():
    """time_public_api's premise: a fresh controller stepped through the public API on a run's
    recorded ticks commands the run's own torques, bit for bit, on every tick."""
    from safesync.assembly.assembly import assemble, build_control_loop, build_controller
    from safesync.benchmarking import time_public_api
    from safesync.control.synchronization_controller import Measurement
    from safesync.settings import load_experiment
    from safesync.simulation.closed_loop import run_closed_loop

    config = load_experiment(ROOT / "configs/ur5_3dof.yaml", ["simulation.duration=0.5"])
    parts = assemble(config)
    loop = build_control_loop(config, parts)
    run = run_closed_loop(
        parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation
    )
    s = run.series
    controller, source = build_controller(config, parts.robot), parts.delayed_human.fresh()
    torques = [
        controller.step(
            Measurement(float(t), s["q"][k], s["qdot"][k], s["p"][k], source.delayed(float(t)))
        ).torque
        for k, t in enumerate(s["t"])
    ]
    np.testing.assert_array_equal(np.array(torques), s["tau"])
    assert time_public_api(config, parts, s).ticks == s["t"].shape[0]


def test_the_public_api_is_timed_on_the_designed_controller_of_an_auto_config():
    """``gains: auto`` on a redundant arm (the shipped ur5_6dof, its posture home the start):
    the timed controller is built from the resolved config and q(0), as the run's, and takes
    every one of the run's ticks; before, ``bench`` refused every auto config (an InputError
    naming the 'auto' gains)."""
    from safesync.assembly.assembly import assemble, build_control_loop
    from safesync.benchmarking import time_public_api
    from safesync.settings import load_experiment
    from safesync.simulation.closed_loop import run_closed_loop

    config = load_experiment(ROOT / "configs/ur5_6dof.yaml", ["simulation.duration=2"])
    assert config.controller.auto_gains
    parts = assemble(config)
    run = run_closed_loop(parts.robot.plant, build_control_loop(config, parts), parts.human,
                          parts.initial_state, parts.simulation)  # fmt: skip
    timing = time_public_api(config, parts, run.series)
    assert timing.ticks == run.series["t"].shape[0] and timing.step_us > 0


def test_bench_cli_json(tmp_path, capsys):
    config = yaml.safe_load((ROOT / "configs/ur5_3dof.yaml").read_text())
    config["robot"]["file"] = str(ROOT / "robots/ur5_3dof.yaml")
    config["simulation"]["duration"] = 0.5
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(config))
    status = app.main(["bench", "--json", "--repeat", "2", "--config", str(path)])
    assert status == 0
    data = json.loads(capsys.readouterr().out)
    (scenario,) = data["scenarios"]
    assert set(scenario) >= {
        "name", "dof", "wall_s", "floor_s", "ratio", "controller_step_us", "api_step_us",
        "api_reference_us", "supervisor_step_us",
    }  # fmt: skip
    assert scenario["name"] == "ur5_3dof" and scenario["dof"] == 3
    assert scenario["ratio"] > 0


def test_bench_rejects_a_bad_repeat(capsys):
    assert app.main(["bench", "--repeat", "0"]) == 2
    assert "--repeat" in capsys.readouterr().err


def test_a_scenario_runs_on_the_plant_its_config_names(monkeypatch):
    """``plant.engine: mujoco``: the timed loop is integrated by MuJoCo's hold on every control
    period (before, bench timed Pinocchio's RK4 whatever the config said), and the floor, four
    Pinocchio ``aba`` per RK4 step, is not claimed for it."""
    from safesync.simulation.integrators import MujocoHold

    calls = []
    advance = MujocoHold.__call__

    def counted(self, state, torque):
        calls.append(1)
        return advance(self, state, torque)

    monkeypatch.setattr(MujocoHold, "__call__", counted)
    overrides = ("plant.engine=mujoco", "plant.integrator=rk4", "simulation.duration=0.2")
    timing = time_scenario(ROOT / "configs/ur5_3dof.yaml", overrides)
    assert timing.plant == "mujoco/rk4" and timing.completed
    config = yaml.safe_load((ROOT / "configs/ur5_3dof.yaml").read_text())
    control_rate = float(config["simulation"]["control_rate"])
    assert len(calls) == round(0.2 * control_rate)
    assert np.isnan(timing.floor_s) and np.isnan(timing.ratio) and timing.wall_s > 0
