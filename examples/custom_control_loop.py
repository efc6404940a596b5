"""Lift the safesync controller into your own control loop, without safesync's simulator.

The synchronization controller is an explicit-state object: give it a measurement every
control period, get a torque back. Everything around it here is hand-written on purpose:

* the robot comes from a robot file (``load_robot``); the controller gets only its *structure*
  (the kinematic and dynamic regressors), never its true lengths or masses;
* gains, bounds and the ICL settings are built by hand: ``ControllerConfig`` and ``IclConfig``
  are the objects a YAML experiment's ``controller`` and ``icl`` sections load into, checked by
  the same rules (``ControllerSettings`` adds the bounds and the control period);
* the human hand follows an ellipse and reaches the controller T seconds late through a
  ``DelayedSource`` (an interpolating delay line fed from the trajectory);
* the "real robot" is a semi-implicit Euler integration of ``robot.plant.forward_dynamics`` at
  1 kHz with the torque held over each 10 ms control period.

Run: ``python examples/custom_control_loop.py --duration 20``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from safesync.control.synchronization_controller import (
    ControllerSettings,
    Measurement,
    SynchronizationController,
)
from safesync.exceptions import RuntimeFault
from safesync.human import DelayedSource, ellipse
from safesync.model import load_robot
from safesync.settings import ControllerConfig, IclConfig, InverseConfig
from safesync.simulation.initial_conditions import solve_initial_configuration

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--delay", type=float, default=0.45, help="human delay T [s]")
    args = parser.parse_args(argv)

    # 1. The robot. robot.plant is the true model (only our Euler "robot" below uses it);
    #    robot.kinematic / robot.dynamic are the structural regressors W_j and W_y.
    robot = load_robot(ROOT / "robots" / "planar_2dof.yaml")
    print(
        f"robot: {robot.dof} DoF, zeta_j = {robot.kinematic.names}, "
        f"{robot.dynamic.size} dynamic base parameters"
    )

    # 2. The controller, by hand. Gains as in configs/planar_2dof_ellipse.yaml.
    control_dt = 0.01  # 100 Hz
    gains = ControllerConfig(
        k_r=3.0,  # k_r, auxiliary-error gain
        k_phi=1.0,  # k_phi, barrier feedback gain
        k1=0.8,  # k_1, task-space gain of J-hat^-1 (pdot_hT + k1 phi e)
        k_icl=100.0,  # k, integral concurrent learning gain
        gamma_kinematic=np.ones(robot.kinematic.size),  # Gamma_1 (diagonal)
        gamma_dynamic=0.5 * np.ones(robot.dynamic.size),  # Gamma_2 (diagonal)
        sigma=0.002,  # sigma, the sigma-modification
        inverse=InverseConfig(method="damped", damping=0.2, threshold=0.3),
    )
    bounds = np.array([0.4, 0.4])  # k_m: |e_pT,i| must stay below these [m]
    settings = ControllerSettings(
        controller=gains,
        icl=IclConfig(stack_size=25, window=0.2),  # N pairs in the stack, window Delta t [s]
        bounds=bounds,
        control_period_s=control_dt,
    )
    zeta_j0 = np.array([0.5, 0.25])  # a poor guess of the link lengths (truth: 0.85, 1.3)
    zeta_y0 = np.zeros(robot.dynamic.size)  # nothing known about the dynamics
    controller = SynchronizationController(
        robot.kinematic, robot.dynamic, settings, zeta_j0, zeta_y0
    )

    # 3. The human and the delay: p_h(t - T) at the control rate.
    human = ellipse(center=[0.9, 0.4], semi_axes=[0.25, 0.15], angular_frequency=0.5)
    delayed = DelayedSource(human, delay_s=args.delay, sample_period_s=control_dt)
    # The own-loop forms write into buffers allocated once and overwritten every tick
    # (controller.step and delayed.delayed are the same calls, returning new arrays).
    buffer, reference = controller.new_buffer(), delayed.new_buffer()

    # 4. Our own "robot": start near the hand, at rest.
    start = human.sample(0.0).position + np.array([0.05, -0.03])
    q = solve_initial_configuration(robot.plant, start, "elbow_up")
    v = np.zeros(robot.dof)

    # 5. The loop: measure, ask for a torque, hold it for 10 plant steps of 1 ms.
    substeps = 10
    h = control_dt / substeps
    steps = int(round(args.duration / control_dt))
    worst_ratio = np.zeros(robot.dof)
    e_p = e_pT = np.zeros(robot.dof)
    t = 0.0
    for k in range(steps + 1):
        t = k * control_dt
        p = robot.plant.task_position(q)  # what our sensors would measure
        try:
            human_delayed = delayed.delayed_into(t, reference)
            controller.step_into(Measurement(t, q, v, p, human_delayed), buffer)
        except RuntimeFault as fault:  # e.g. BarrierViolation: stop the robot, report
            print(f"controller fault at t = {t:.2f} s: {fault}")
            return 1
        e_p = human.sample(t).position - p  # the true (undelayed) error, for the report only
        e_pT = buffer.error_delayed  # the buffer's array: the last tick's at the end
        worst_ratio = np.maximum(worst_ratio, np.abs(e_p) / bounds)
        if k == steps:
            break
        for _ in range(substeps):  # semi-implicit Euler with the torque held
            v = v + h * robot.plant.forward_dynamics(q, v, buffer.torque)
            q = robot.plant.integrate(q, h * v)

    print(f"after {t:.2f} s with T = {args.delay} s:")
    print(f"  |e_p|  = {np.linalg.norm(e_p):.4f} m  (true error)")
    print(f"  |e_pT| = {np.linalg.norm(e_pT):.4f} m  (delayed error the controller sees)")
    print(f"  max |e_p,i| / k_m,i = {np.round(worst_ratio, 4).tolist()}")
    print(
        f"  zeta_j = {np.round(controller.state.zeta_j, 4).tolist()} "
        f"(true {robot.kinematic.zeta_true.tolist()})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
