"""``biped export POLICY --onnx OUT.onnx``: a trained policy's actor as ONNX plus its JSON sidecar."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="export a trained policy's actor as ONNX (run by onnxruntime alone) with a JSON sidecar",
        description="Write the actor (action clipping or squashing baked in) as OUT.onnx and, beside it, OUT.json "
        "naming each observation and action entry with its unit and the env the policy was trained in. "
        "`biped eval OUT.onnx` runs it without torch or JAX.",
    )
    p.add_argument("model", type=Path, metavar="DIR_OR_MODEL", help="a run folder (its best model) or a policy zip")
    p.add_argument("--onnx", type=Path, required=True, metavar="OUT.onnx")
    p.set_defaults(handler=_export)


def _export(args: argparse.Namespace) -> int:
    from biped.deploy.onnx_export import export_onnx
    from biped.errors import ConfigError
    from biped.rl.train import best_model_in

    src: Path = args.model
    if not src.exists():
        raise ConfigError(f"{src}: no such run folder or model file")
    onnx_path, sidecar = export_onnx(best_model_in(src) if src.is_dir() else src, args.onnx)
    print(f"wrote {onnx_path}, {sidecar}")
    return 0
