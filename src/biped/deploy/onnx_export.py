"""A trained policy's actor as an ONNX file, run with onnxruntime alone (no torch, no JAX), and its JSON sidecar.

The actor is written layer by layer from the policy's weights (``MatMul``, ``Add``, ``Relu``/``Tanh``), with what
SB3's ``predict(deterministic=True)`` does after the network baked in: the Gaussian mean clipped to the action box
(PPO), or the ``tanh`` squash rescaled from ``[-1, 1]`` to the action box (DDPG, TD3, SAC). No observation
normalization is used by any config here, so none is needed. Input ``obs`` ``[N, obs_dim]`` float32, output
``action`` ``[N, act_dim]`` float32.

The sidecar ``OUT.json`` names each observation and action entry with its unit and scale, and keeps the env
keywords the policy was trained with, so ``biped eval OUT.onnx`` rebuilds the same env.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped.errors import BipedError
from biped.io import atomic_write_text
from biped.rl.algos import (
    ModelFileError,
    env_kwargs_from_json,
    env_kwargs_to_json,
    load_policy,
    read_model_info,
)
from biped.robot import names

SIDECAR_FORMAT = "biped-onnx-policy/1"
OPSET = 17


@dataclass(frozen=True)
class Dense:
    """One affine layer ``y = x @ w + b`` followed by ``activation`` (``relu``, ``tanh`` or None)."""

    w: NDArray[np.float32]
    b: NDArray[np.float32]
    activation: str | None


def _activation_name(fn: Any) -> str:
    """``relu`` or ``tanh``, told apart by their value at -1 (works for torch modules and JAX functions)."""
    import torch

    if isinstance(fn, type) and issubclass(fn, torch.nn.Module):
        fn = fn()
    torch_fn = isinstance(fn, torch.nn.Module)
    v = float(fn(torch.tensor(-1.0))) if torch_fn else float(np.asarray(fn(np.float32(-1.0))))
    if v == 0.0:
        return "relu"
    if abs(v - np.tanh(-1.0)) < 1e-6:
        return "tanh"
    raise ModelFileError(f"unsupported activation {fn!r} (relu and tanh are exported)")


def _torch_layers(seq: Any, activation: str) -> list[Dense]:
    import torch

    out: list[Dense] = []
    for m in seq:
        if isinstance(m, torch.nn.Linear):
            out.append(
                Dense(m.weight.detach().numpy().T.astype(np.float32), m.bias.detach().numpy().astype(np.float32), None)
            )
        elif out and isinstance(m, torch.nn.ReLU | torch.nn.Tanh):
            out[-1] = Dense(out[-1].w, out[-1].b, "relu" if isinstance(m, torch.nn.ReLU) else "tanh")
    return out


def _flax_layers(params: dict[str, Any], activation: str, last: str | None) -> list[Dense]:
    dense = sorted((k for k in params if k.startswith("Dense_")), key=lambda k: int(k.split("_")[1]))
    out = []
    for i, k in enumerate(dense):
        act = activation if i < len(dense) - 1 else last
        out.append(Dense(np.asarray(params[k]["kernel"], np.float32), np.asarray(params[k]["bias"], np.float32), act))
    return out


def actor_layers(model: Any, algo: str, backend: str) -> tuple[list[Dense], str]:
    """The actor's layers and what follows them (``clip`` or ``none``): the deterministic action in ``[-1, 1]``."""
    pol = model.policy
    if backend == "sb3":
        if algo == "ppo":
            act = _activation_name(pol.activation_fn)
            layers = [*_torch_layers(pol.mlp_extractor.policy_net, act), *_torch_layers([pol.action_net], act)]
            return layers, "clip"
        if algo in ("ddpg", "td3"):
            return _torch_layers(pol.actor.mu, _activation_name(pol.actor.mu[1])), "none"
        if algo == "sac":
            act = _activation_name(pol.actor.latent_pi[1])
            layers = [*_torch_layers(pol.actor.latent_pi, act), *_torch_layers([pol.actor.mu], act)]
            layers[-1] = Dense(layers[-1].w, layers[-1].b, "tanh")
            return layers, "none"
    else:
        params = pol.actor_state.params["params"]
        act = _activation_name(pol.actor.activation_fn)
        if algo == "ppo":
            return _flax_layers(params, act, None), "clip"
        if algo in ("ddpg", "td3"):
            return _flax_layers(params, act, "tanh"), "none"
    raise ModelFileError(f"exporting a {backend} {algo} policy is not supported (PPO, DDPG, TD3; SAC on sb3)")


def build_onnx(layers: list[Dense], after: str, low: NDArray[np.float32], high: NDArray[np.float32]) -> Any:
    """The ONNX model of an MLP actor (see the module docstring)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    nodes, inits, x = [], [], "obs"
    for i, layer in enumerate(layers):
        inits += [numpy_helper.from_array(layer.w, f"w{i}"), numpy_helper.from_array(layer.b, f"b{i}")]
        nodes += [
            helper.make_node("MatMul", [x, f"w{i}"], [f"m{i}"]),
            helper.make_node("Add", [f"m{i}", f"b{i}"], [f"h{i}"]),
        ]
        x = f"h{i}"
        if layer.activation is not None:
            op = {"relu": "Relu", "tanh": "Tanh"}[layer.activation]
            nodes.append(helper.make_node(op, [x], [f"a{i}"]))
            x = f"a{i}"
    if after == "clip":  # a Gaussian policy's mean, clipped to the action box (SB3 clips, it does not rescale)
        inits += [numpy_helper.from_array(low, "lo"), numpy_helper.from_array(high, "hi")]
        nodes += [helper.make_node("Max", [x, "lo"], ["cl0"]), helper.make_node("Min", ["cl0", "hi"], ["action"])]
    else:  # a squashed actor's [-1, 1] rescaled to the action box (SB3's unscale_action)
        half = ((high - low) / 2).astype(np.float32)
        mid = ((high + low) / 2).astype(np.float32)
        inits += [numpy_helper.from_array(half, "half"), numpy_helper.from_array(mid, "mid")]
        nodes += [helper.make_node("Mul", [x, "half"], ["sc"]), helper.make_node("Add", ["sc", "mid"], ["action"])]
    obs_dim, act_dim = layers[0].w.shape[0], layers[-1].w.shape[1]
    graph = helper.make_graph(
        nodes,
        "biped_actor",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", obs_dim])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", act_dim])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="biped")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def observation_entries(env_kwargs: dict[str, Any]) -> list[dict[str, Any]]:
    """Each observation entry: index, name, unit and the scale the env multiplies the quantity by."""
    entries: list[dict[str, Any]] = []

    def add(block: str, items: list[str], unit: str, scale: float = 1.0) -> None:
        for item in items:
            entries.append({"index": len(entries), "name": f"{block}[{item}]", "unit": unit, "scale": scale})

    joints = list(names.JOINT_NAMES)
    task = env_kwargs.get("task")
    if task is None:  # the paper's env: biped.envs.biped_walk.OBS_LAYOUT
        from biped.envs.biped_walk import OBS_LAYOUT

        paper: dict[str, list[str]] = {
            "joint_pos": joints,
            "joint_vel": joints,
            "com_pos": ["x", "y", "z"],
            "foot_contact": ["left", "right"],
            "waist_rpy": ["roll", "pitch", "yaw"],
            "waist_angvel": ["x", "y", "z"],
            "com_vel": ["x", "y", "z"],
        }
        for block, _, unit in OBS_LAYOUT:
            add(block, paper[block], unit)
        return entries
    from biped.control.hybrid import OBS_SCALE

    n_act = task.action.size
    items: dict[str, tuple[list[str], str]] = {
        "joint_pos": (joints, "rad"),
        "joint_vel": (joints, "rad/s"),
        "imu_quat": (["w", "x", "y", "z"], "-"),
        "imu_gyro": (["x", "y", "z"], "rad/s"),
        "imu_accel": (["x", "y", "z"], "m/s^2"),
        "foot_touch": (["left", "right"], "0/1"),
        "prev_action": ([str(i) for i in range(n_act)], "-"),
        "command": (["vx"], "m/s"),
        "clock": (["sin", "cos"], "-"),
        "gait_ref": (joints, "rad"),
    }
    for block in task.observation:
        its, unit = items[block]
        add(block, its, unit, OBS_SCALE.get(block, 1.0))
    return entries


def action_entries(env_kwargs: dict[str, Any]) -> list[dict[str, Any]]:
    task = env_kwargs.get("task")
    joints = list(names.JOINT_NAMES)
    if task is None:
        mode = env_kwargs.get("action_mode", "position")
        meaning = (
            "joint target: 0 standing pose, -1/+1 joint limits" if mode == "position" else "PWM, ±1 = ± stall torque"
        )
        return [{"index": i, "name": j, "unit": "-", "meaning": meaning} for i, j in enumerate(joints)]
    bound = list(task.action.bound) * 2
    out = [
        {
            "index": i,
            "name": j,
            "unit": "rad at |a| = 1",
            "bound_rad": bound[i],
            "meaning": f"{task.action.mode} offset on the spline reference"
            if task.action.mode == "residual"
            else "joint angle about the standing pose",
        }
        for i, j in enumerate(joints)
    ]
    if task.action.size > len(joints):
        out.append(
            {
                "index": len(joints),
                "name": "clock_rate",
                "unit": "-",
                "meaning": f"gait clock pace 1 ± {task.action.timing}·a",
            }
        )
    return out


def export_onnx(model_path: str | Path, out: str | Path) -> tuple[Path, Path]:
    """Write the actor of ``model_path`` as ONNX (``out``) and its sidecar (``out`` with ``.json``)."""
    import onnx

    model_path, out = Path(model_path), Path(out)
    if out.suffix != ".onnx":
        raise BipedError(f"--onnx: {out}: the file name must end in .onnx")
    info = read_model_info(model_path)
    model, env_kwargs = load_policy(model_path)
    layers, after = actor_layers(model, info.algo, info.backend)
    space: Any = model.action_space
    low, high = np.asarray(space.low, np.float32), np.asarray(space.high, np.float32)
    obs_dim = int(np.prod(model.observation_space.shape or (0,)))
    if layers[0].w.shape[0] != obs_dim or layers[-1].w.shape[1] != low.size:
        raise ModelFileError(f"{model_path}: the actor's layers do not match its spaces")
    onnx_model = build_onnx(layers, after, low, high)
    sidecar: dict[str, Any] = {
        "format": SIDECAR_FORMAT,
        "source": str(model_path),
        "algo": info.algo,
        "backend": info.backend,
        "input": {"name": "obs", "size": obs_dim},
        "output": {"name": "action", "size": int(low.size), "low": low.tolist(), "high": high.tolist()},
        "control_dt_s": 0.02,
        "observation": observation_entries(env_kwargs),
        "action": action_entries(env_kwargs),
        "env_kwargs": env_kwargs_to_json(env_kwargs),
    }
    if len(sidecar["observation"]) != obs_dim:
        raise ModelFileError(f"{model_path}: {len(sidecar['observation'])} named observation entries for {obs_dim}")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp.onnx")
    onnx.save(onnx_model, str(tmp))
    side = atomic_write_text(out.with_suffix(".json"), json.dumps(sidecar, indent=2) + "\n")
    tmp.replace(out)
    return out, side


class OnnxPolicy:
    """An exported actor run by onnxruntime on one thread, with SB3's ``predict`` signature."""

    def __init__(self, path: str | Path) -> None:
        import onnxruntime as ort

        p = Path(path)
        side = p.with_suffix(".json")
        if not p.is_file():
            raise ModelFileError(f"{p}: no such ONNX file")
        if not side.is_file():
            raise ModelFileError(f"{p}: no sidecar {side.name} beside it (written by biped export)")
        try:
            self.meta = json.loads(side.read_text())
        except json.JSONDecodeError:
            raise ModelFileError(f"{side}: not a biped policy sidecar") from None
        if self.meta.get("format") != SIDECAR_FORMAT:
            raise ModelFileError(f"{side}: not a biped policy sidecar (format {self.meta.get('format')!r})")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = opts.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(p), opts, providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime raises its own exception types
            raise ModelFileError(f"{p}: not a loadable ONNX model ({type(err).__name__})") from None
        self.obs_size = int(self.meta["input"]["size"])

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The env keywords the policy was trained with, validated as a model zip's are."""
        return env_kwargs_from_json(self.meta["env_kwargs"], "sidecar")

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        if x.shape[-1] != self.obs_size:
            raise ModelFileError(f"the ONNX policy takes {self.obs_size} observation entries, got {x.shape[-1]}")
        a = self.session.run(["action"], {"obs": x.reshape(1, -1) if single else x})[0]
        return (a[0] if single else a), None
