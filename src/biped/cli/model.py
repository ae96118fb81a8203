"""``biped model info | export | check``."""

from __future__ import annotations

import argparse
from pathlib import Path

from biped.cli.common import add_robot_arg, robot_from
from biped.errors import BipedError
from biped.io import atomic_write_text


def register(sub: argparse._SubParsersAction) -> None:
    model = sub.add_parser("model", help="the robot description: info, export, workspace check")
    msub = model.add_subparsers(dest="model_command", required=True, parser_class=type(model))

    info = msub.add_parser("info", help="print the DH table, masses, limits, total mass and leg length")
    add_robot_arg(info)
    info.set_defaults(handler=_info)

    export = msub.add_parser("export", help="write the URDF and/or the MuJoCo MJCF")
    add_robot_arg(export)
    export.add_argument("--urdf", type=Path, metavar="PATH")
    export.add_argument("--mjcf", type=Path, metavar="PATH")
    export.add_argument("--mount", choices=("planar", "free"), default="planar")
    export.set_defaults(handler=_export)

    check = msub.add_parser("check", help="foot workspace within the joint limits: report and plot")
    add_robot_arg(check)
    check.add_argument("--out", type=Path, default=Path("runs/model_check"), metavar="DIR")
    check.set_defaults(handler=_check)


def _info(args: argparse.Namespace) -> None:
    from biped.robot.summary import describe

    print(describe(robot_from(args)))


def _export(args: argparse.Namespace) -> int:
    from biped.robot.mjcf import to_mjcf
    from biped.robot.urdf import to_urdf

    if args.urdf is None and args.mjcf is None:
        raise BipedError("nothing to export: give --urdf PATH and/or --mjcf PATH")
    robot = robot_from(args)
    if args.urdf is not None:
        print(f"wrote {atomic_write_text(args.urdf, to_urdf(robot))}")
    if args.mjcf is not None:
        from biped.control.pid import load_gains

        gains = load_gains().arrays()  # the servos as the project runs them: Table II's P and D in the drives
        print(f"wrote {atomic_write_text(args.mjcf, to_mjcf(robot, args.mount, gains=gains))}")
    return 0


def _check(args: argparse.Namespace) -> None:
    from biped.kinematics.workspace import compute_workspace
    from biped.plots.workspace import plot_workspace

    robot = robot_from(args)
    ws = compute_workspace(robot)
    xr, zr = ws.x_range, ws.z_range
    print(f"sole workspace (hip frame, flat foot, knee forward): area {ws.area:.4f} m²")
    print(f"  x in [{xr[0]:.3f}, {xr[1]:.3f}] m, z in [{zr[0]:.3f}, {zr[1]:.3f}] m")
    for frac in (0.95, 0.9, 0.85, 0.8):
        z = -frac * robot.leg_length
        lo, hi = ws.max_step_at_height(z)
        print(
            f"  hip height {-z:.3f} m ({frac:.0%} of leg): sole x from {lo:+.3f} to {hi:+.3f} m "
            f"(symmetric sweep under the hip {2 * min(-lo, hi):.3f} m)"
        )
    print(f"wrote {plot_workspace(robot, ws, args.out / 'workspace.png')}")
