"""``biped walk``: the cubic-spline gait tracked by PID, simulated, measured, plotted and filmed."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports MuJoCo: the video renders offscreen

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from biped.cli.common import add_engine_arg, add_robot_arg, bounded_float, robot_from

if TYPE_CHECKING:
    from biped.gait.params import GaitParams

#: Simulated runs at least this long get a progress bar, s.
PROGRESS_MIN_DURATION = 3.0


def register(sub: argparse._SubParsersAction) -> None:
    walk = sub.add_parser(
        "walk",
        help="walk with the cubic-spline gait and PID: metrics, figures, trajectory and video",
        description="Start from standing, walk the spline gait under PID control, stop, and write metrics.json, "
        "the config used, Fig. 4/5 and the CoM/ZMP plot, trajectory.npz and walk.mp4 into --out.",
    )
    add_robot_arg(walk)
    walk.add_argument("--duration", type=bounded_float("--duration", 0.0, 600.0), default=20.0, metavar="S")
    walk.add_argument("--stride", type=bounded_float("--stride", 0.0, 1.0), metavar="M", help="stride length")
    walk.add_argument("--period", type=bounded_float("--period", 0.0, 10.0), metavar="S", help="gait cycle")
    walk.add_argument("--gait", type=Path, metavar="FILE", help="gait parameters YAML (default: configs/gait.yaml)")
    walk.add_argument("--gains", type=Path, metavar="FILE", help="PID gains YAML (default: configs/pid.yaml)")
    walk.add_argument("--friction", type=bounded_float("--friction", 0.0, 10.0), metavar="MU", help="floor friction")
    walk.add_argument("--mount", choices=("planar", "free"), default="planar")
    add_engine_arg(walk)
    walk.add_argument(
        "--terrain",
        nargs="?",
        const="",
        metavar="KIND:PARAMS",
        help="ground to walk on (slope:5, stairs:0.03:0.25, rough:0.01:0.2, patches:0.3:0.5; default flat); "
        "alone, lists the kinds. On slopes and stairs the gait is planned for the terrain",
    )
    walk.add_argument("--blind", action="store_true", help="walk the flat gait whatever the terrain")
    walk.add_argument("--feedforward", action="store_true", help="add mj_inverse feed-forward torques (off: paper)")
    walk.add_argument("--video", action=argparse.BooleanOptionalAction, default=True, help="render walk.mp4")
    walk.add_argument("--bag", type=Path, metavar="PATH", help="also write the run as a ROS bag (.bag or ROS 2 dir)")
    walk.add_argument("--seed", type=int, default=0, help="recorded for reproducibility (the run is deterministic)")
    walk.add_argument("--out", type=Path, default=Path("runs/walk"), metavar="DIR")
    walk.set_defaults(handler=_walk)


def _gait_from(args: argparse.Namespace) -> GaitParams:
    """Gait file (or defaults) with the --stride/--period overrides, validated."""
    from biped.configio import validate
    from biped.gait.params import GaitParams, load_gait

    gait = load_gait(args.gait)
    update = {k: v for k, v in (("stride_length", args.stride), ("period", args.period)) if v is not None}
    return validate(GaitParams, {**gait.model_dump(), **update}, "walk options") if update else gait


def _summary(metrics: dict[str, Any]) -> str:
    from biped.robot.names import JOINT_NAMES

    rows = [
        f"{'joint':<12} {'RMSE [rad]':>11} {'max |e| [rad]':>14} {'peak |qd| [rad/s]':>18} {'peak |tau| [N·m]':>17}"
    ]
    for j in JOINT_NAMES:
        rows.append(
            f"{j:<12} {metrics['rmse_rad'][j]:>11.4f} {metrics['max_abs_error_rad'][j]:>14.4f}"
            f" {metrics['peak_joint_speed_rad_s'][j]:>18.2f} {metrics['peak_torque_nm'][j]:>17.2f}"
        )

    def num(v: Any, fmt: str) -> str:
        return "null" if v is None else format(v, fmt)

    stride = metrics["stride_length_m"]
    fell = f"yes, at {metrics['fall_time_s']:.2f} s ({metrics['fall_reason']})" if metrics["fell"] else "no"
    rows += [
        "",
        f"fell                {fell}",
        f"distance            {metrics['distance_m']:.3f} m in {metrics['duration_s']:.2f} s "
        f"(mean speed {num(metrics['mean_speed_mps'], '.3f')} m/s, commanded "
        f"{metrics['commanded']['speed_mps']:.3f})",
        f"stride length       {num(stride['mean'], '.4f')} ± {num(stride['std'], '.4f')} m "
        f"(commanded {metrics['commanded']['stride_length_m']})",
        f"foot placement err  {num(metrics['foot_placement_error_m'], '.4f')} m",
        f"CoM height          {num(metrics['com_height_m']['mean'], '.4f')} ± "
        f"{num(metrics['com_height_m']['std'], '.4f')} m",
        f"waist pitch std     {metrics['waist_pitch_rad_std']:.4f} rad",
        f"energy              {metrics['energy_j']:.2f} J, "
        f"cost of transport {num(metrics['cost_of_transport'], '.3f')}",
        f"servo envelope      largest excess over the torque-speed line {metrics['torque_speed_excess_nm']:+.3f} N·m "
        "(<= 0: inside)",
    ]
    return "\n".join(rows)


class _LazyBar:
    """A tqdm bar over physics steps that starts at the first step, so planning time does not skew its rate."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled = total, enabled
        self._bar: Any = None

    def update(self, n: int) -> None:
        if not self.enabled:
            return
        if self._bar is None:
            import sys

            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc="simulating", unit="step", file=sys.stderr)
        self._bar.update(n)

    def __enter__(self) -> _LazyBar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.close()


def _walk(args: argparse.Namespace) -> int:
    import sys

    import yaml

    from biped.terrain import kinds_help, parse_terrain

    if args.terrain == "":
        print(kinds_help())
        return 0
    terrain = parse_terrain(args.terrain)

    from biped.control.pid import load_gains
    from biped.eval.walk import run_walk
    from biped.gait.generator import Gait
    from biped.io import atomic_write_text, write_json
    from biped.plots.gait import plot_com_zmp, plot_spline_cycle, plot_tracking

    robot = robot_from(args)
    gait = _gait_from(args)
    gains = load_gains(args.gains)
    from biped.sim.engines import physics_timestep

    n_steps = round(args.duration / physics_timestep(args.engine, robot))
    bar = _LazyBar(n_steps, enabled=args.duration >= PROGRESS_MIN_DURATION)
    if bar.enabled:
        print("planning the gait ...", file=sys.stderr)
    with bar:
        result = run_walk(
            robot,
            gait,
            gains,
            duration=args.duration,
            friction=args.friction,
            mount=args.mount,
            feedforward=args.feedforward,
            seed=args.seed,
            record_video=args.video,
            progress=bar.update,
            terrain=terrain,
            blind=args.blind,
            engine=args.engine,
        )
    out: Path = args.out
    metrics = result.metrics
    written = [
        write_json(out / "metrics.json", metrics),
        atomic_write_text(out / "robot.yaml", yaml.safe_dump(robot.model_dump(mode="json"), sort_keys=False)),
        atomic_write_text(out / "gait.yaml", yaml.safe_dump(gait.model_dump(mode="json"), sort_keys=False)),
        atomic_write_text(out / "gains.yaml", yaml.safe_dump(gains.model_dump(mode="json"), sort_keys=False)),
        result.trajectory.save(out / "trajectory.npz"),
        plot_tracking(result.trajectory, metrics["rmse_rad"], out / "fig5_tracking.png"),
    ]
    if isinstance(result.gait, Gait):  # the periodic cycle and its flat-ground CoM/ZMP plan
        written += [
            plot_spline_cycle(result.gait, out / "fig4_spline.png"),
            plot_com_zmp(result.gait, result.trajectory, robot, out / "com_zmp.png"),
        ]
    if args.video and len(result.qpos_frames):
        from tqdm import tqdm

        from biped.robot.mjcf import build_model
        from biped.sim.render import Overlay, render_video

        model = build_model(robot, args.mount, terrain=terrain)
        overlay = Overlay(metrics["commanded"]["speed_mps"], title="spline + PID", speed_window_s=gait.period)
        with tqdm(total=len(result.qpos_frames), desc="rendering", unit="frame", file=sys.stderr) as frames:
            written.append(
                render_video(
                    model, result.qpos_frames, out / "walk.mp4", result.fps, progress=frames.update, overlay=overlay
                )
            )
    if args.bag is not None:
        from biped.ros.bag import write_bag

        written.append(write_bag(result.trajectory, robot, args.bag))
    print(_summary(metrics))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
