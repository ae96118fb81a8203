"""Which servo model, and which physics step? The spline walk and a step response at 1, 2 and 4 ms with the servo as
MuJoCo's ``dcmotor`` (its PID inside MuJoCo's step, ours), as the servo it replaced (``general`` drive with implicit
P and D, a back-EMF actuator, the joint's current limit and the PID's integral advanced in Python), and as the same
PID in Python (explicit) commanding the dcmotor's torque, side by side.

    .venv/bin/python benchmarks/bench_servo.py [--duration 20] [--out docs/data/bench_servo.json]

For each timestep and controller: the 20 s spline walk at the paper's defaults, one command per physics step (fell,
worst joint RMSE, distance, stride, cost of transport, peak torque and joint speed, the largest excess over the
torque-speed line, wall time), and the largest deviation of a 0.2 rad step response on every joint (robot in the
air, no gravity) from the Python PID run at 0.1 ms, which stands for the continuous-time controller. The robot
config's ``simulation.timestep`` and the servo model are chosen from this table (docs/robot.md).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from biped.control.pid import PIDController, PIDGains, load_gains
from biped.control.servo import JointServos
from biped.envs.biped_walk import standing_pose
from biped.eval.metrics import gait_metrics
from biped.eval.walk import fall_reason
from biped.gait.generator import make_gait
from biped.gait.params import load_gait
from biped.robot import names
from biped.robot.config import RobotConfig, load_robot
from biped.robot.mjcf import build_spec
from biped.sim.simulator import Simulator
from biped.sim.trajectory import TrajectoryRecorder

ROOT = Path(__file__).resolve().parents[1]
TIMESTEPS = (0.001, 0.002, 0.004)
#: The servo models that are compared.
CONTROLLERS = {
    "dcmotor": "MuJoCo dcmotor with its PID (ours)",
    "legacy": "general drive + back-EMF actuator, integral in Python (replaced)",
    "python": "PID in Python (explicit) through the dcmotor",
}
ZERO = PIDGains(kp=np.zeros(6), ki=np.zeros(6), kd=np.zeros(6))


def with_timestep(robot: RobotConfig, timestep: float) -> RobotConfig:
    return robot.model_copy(update={"simulation": robot.simulation.model_copy(update={"timestep": timestep})})


def legacy_model(robot: RobotConfig, gains: PIDGains) -> mujoco.MjModel:
    """The servo before the dcmotor: per joint a ``general`` drive ``ctrl - kp·q - kd·q̇`` clamped to ± the stall
    torque, a back-EMF actuator ``-(stall/no_load_speed)·q̇`` and the joint's ``actuatorfrcrange`` as the current
    limit."""
    spec = build_spec(robot)
    for act in list(spec.actuators):
        spec.delete(act)
    b = robot.back_emf_damping
    for i, joint in enumerate(names.JOINT_NAMES):
        stall = float(robot.effort_limit[i])
        j = spec.joint(joint)
        j.actfrclimited, j.actfrcrange = mujoco.mjtLimited.mjLIMITED_TRUE, [-stall, stall]
        drive = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        drive.gaintype, drive.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
        drive.gainprm[0] = 1.0
        drive.biasprm[:3] = [0.0, -gains.kp[i], -gains.kd[i]]
        drive.forcelimited, drive.forcerange = mujoco.mjtLimited.mjLIMITED_TRUE, [-stall, stall]
    for i, joint in enumerate(names.JOINT_NAMES):
        emf = spec.add_actuator(name=f"{joint}_back_emf", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        emf.gaintype, emf.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
        emf.gainprm[0] = 0.0
        emf.biasprm[:3] = [0.0, 0.0, -b[i]]
    model: mujoco.MjModel = spec.compile()
    return model


class LegacyServo:
    """The replaced servo's Python half: ``ctrl = kp·q_ref + (kd + b)·q̇_ref + ki·I`` (``b·q̇_ref`` the back-EMF
    feed-forward), the integral advanced after each step by the trapezoidal rule with conditional-integration
    anti-windup and clamped to ``stall/ki``."""

    def __init__(self, sim: Simulator, gains: PIDGains) -> None:
        self.sim, self.g = sim, gains
        self.limit = sim.robot.effort_limit
        self.b = sim.robot.back_emf_damping
        self.i_max = gains.integral_limit(self.limit)
        self.integral = np.zeros(6)

    def step(self, q_ref: NDArray[np.float64], qd_ref: NDArray[np.float64]) -> None:
        g, sim = self.g, self.sim
        e0 = q_ref - sim.joint_pos()
        sim.data.ctrl[: names.N_JOINTS] = g.kp * q_ref + (g.kd + self.b) * qd_ref + g.ki * self.integral
        sim.advance(1)
        e1 = q_ref - sim.joint_pos()
        u_pd = g.kp * e1 + g.kd * (qd_ref - sim.joint_vel())
        trial = self.integral + 0.5 * sim.dt * (e0 + e1)
        u = u_pd + g.ki * trial
        windup = (np.abs(u) > self.limit) & (u * e1 > 0)
        self.integral = np.clip(np.where(windup, self.integral, trial), -self.i_max, self.i_max)


def make_sim(robot: RobotConfig, gains: PIDGains, controller: str) -> Simulator:
    if controller == "legacy":
        return Simulator(robot, model=legacy_model(robot, gains))
    return Simulator(robot, gains=gains if controller == "dcmotor" else ZERO)


def walk(robot: RobotConfig, gains: PIDGains, duration: float, controller: str) -> dict[str, Any]:
    """The spline walk with one of :data:`CONTROLLERS`, one command per physics step, measured as ``biped walk``."""
    gait = load_gait()
    planned = make_gait(robot, gait, duration)
    sim = make_sim(robot, gains, controller)
    sim.reset(planned.initial_pose(), x=planned.start_x(), pitch=gait.waist_pitch)
    n = round(duration / sim.dt)
    t = np.arange(n + 1) * sim.dt
    q_ref, qd_ref = planned.reference(t), planned.reference(t, 1)
    servos = JointServos(sim, gains) if controller == "dcmotor" else None
    legacy = LegacyServo(sim, gains) if controller == "legacy" else None
    pid = PIDController(gains, robot.effort_limit, sim.dt)
    rec = TrajectoryRecorder()
    rec.record(sim, q_ref[0], qd_ref[0])
    fell_at = None
    for k in range(n):
        if servos is not None:
            servos.track(q_ref[k], qd_ref[k], 1)
        elif legacy is not None:
            legacy.step(q_ref[k], qd_ref[k])
        else:
            sim.step(pid(q_ref[k], sim.joint_pos(), qd_ref[k], sim.joint_vel()))
        rec.record(sim, q_ref[k + 1], qd_ref[k + 1])
        if fall_reason(sim, gait.hip_height(robot)) is not None:
            fell_at = sim.time
            break
    window = (planned.walking_window[0] - 0.1, planned.walking_window[1] + 0.1)
    m = gait_metrics(rec.finish(), robot, fall_time=fell_at, planned_footholds=planned.footholds, window=window)
    return {
        "fell": m["fell"],
        "rmse_max_rad": m["rmse_max_rad"],
        "distance_m": m["distance_m"],
        "stride_m": m["stride_length_m"]["mean"],
        "cost_of_transport": m["cost_of_transport"],
        "peak_torque_nm": max(m["peak_torque_nm"].values()),
        "peak_joint_speed_rad_s": max(m["peak_joint_speed_rad_s"].values()),
        "torque_speed_excess_nm": m["torque_speed_excess_nm"],
    }


def step_response(robot: RobotConfig, gains: PIDGains, controller: str) -> np.ndarray:
    """Joint angles every 20 ms over 0.5 s after a 0.2 rad step on every joint, robot in the air without gravity."""
    sim = make_sim(robot, gains, controller)
    sim.model.opt.gravity[:] = 0.0
    q0 = standing_pose(0.4)
    sim.reset(q0)
    sim.data.qpos[1] += 0.5
    sim.forward()
    q1, per = q0 + 0.2, round(0.02 / sim.dt)
    servos = JointServos(sim, gains) if controller == "dcmotor" else None
    legacy = LegacyServo(sim, gains) if controller == "legacy" else None
    pid = PIDController(gains, robot.effort_limit, sim.dt)
    out = []
    for _ in range(25):
        for _ in range(per):
            if servos is not None:
                servos.track(q1, None, 1)
            elif legacy is not None:
                legacy.step(q1, np.zeros(6))
            else:
                sim.step(pid(q1, sim.joint_pos(), np.zeros(6), sim.joint_vel()))
        out.append(sim.joint_pos())
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="walk duration, s")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "bench_servo.json")
    args = parser.parse_args()
    base, gains = load_robot(), load_gains().arrays()
    reference = step_response(with_timestep(base, 1e-4), gains, "python")
    rows: list[dict[str, Any]] = []
    for ts in TIMESTEPS:
        robot = with_timestep(base, ts)
        for controller, label in CONTROLLERS.items():
            t0 = time.perf_counter()
            row = walk(robot, gains, args.duration, controller)
            wall = time.perf_counter() - t0
            error = float(np.abs(step_response(robot, gains, controller) - reference).max())
            rows.append(
                {
                    "timestep_ms": ts * 1e3,
                    "controller": label,
                    **row,
                    "walk_wall_s": wall,
                    "step_response_error_rad": error,
                }
            )
    print(
        f"| timestep | controller | {args.duration:g} s walk: fell | worst RMSE rad | distance m | stride m "
        "| cost of transport | peak torque N·m | peak speed rad/s | walk wall s | step response vs 0.1 ms PID, rad |"
        "\n|---|---|---|---|---|---|---|---|---|---|---|"
    )

    def num(v: float | None, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    for r in rows:
        print(
            f"| {r['timestep_ms']:g} ms | {r['controller']} | {'yes' if r['fell'] else 'no'} | {r['rmse_max_rad']:.4f}"
            f" | {num(r['distance_m'], '.3f')} | {num(r['stride_m'], '.4f')} | {num(r['cost_of_transport'], '.3f')}"
            f" | {r['peak_torque_nm']:.2f} | {r['peak_joint_speed_rad_s']:.2f} | {r['walk_wall_s']:.1f}"
            f" | {r['step_response_error_rad']:.5f} |"
        )
    result = {
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
        "mujoco": mujoco.__version__,
        "walk_duration_s": args.duration,
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
