"""``biped export --onnx``: the ONNX actor equals the trained actor, runs in ``biped eval`` without the training
stack, and refuses files that are not policies or do not fit their env."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from biped.deploy.onnx_export import OnnxPolicy
from biped.envs import make_task_env
from biped.paths import MODELS_DIR
from biped.rl.algos import load_policy
from test_cli_rl import assert_one_line_error, run_cli


def recorded_observations(model_zip: Path, n: int = 200) -> np.ndarray:
    """Observations of the trained policy's own walk (``n`` control steps from a seeded reset)."""
    model, kwargs = load_policy(model_zip)
    env = make_task_env(kwargs)
    obs, _ = env.reset(seed=11)
    out = []
    for _ in range(n):
        out.append(obs)
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    return np.array(out, np.float32)


@pytest.mark.parametrize("name", ["walk.zip", "ddpg_paper.zip"])
def test_onnx_actor_equals_the_trained_actor(tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str) -> None:
    onnx = tmp_path / f"{Path(name).stem}.onnx"
    code, _, err = run_cli(["export", str(MODELS_DIR / name), "--onnx", str(onnx)], capsys)
    assert code == 0, err
    meta = json.loads(onnx.with_suffix(".json").read_text())
    assert len(meta["observation"]) == meta["input"]["size"] and all("unit" in e for e in meta["observation"])
    assert len(meta["action"]) == meta["output"]["size"]
    model, _ = load_policy(MODELS_DIR / name)
    obs = recorded_observations(MODELS_DIR / name)
    expected = np.array([model.predict(o, deterministic=True)[0] for o in obs])
    got, _ = OnnxPolicy(onnx).predict(obs)
    np.testing.assert_allclose(got, expected, atol=1e-5, rtol=0)


def test_onnx_policy_walks_like_the_zip_in_biped_eval(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    onnx = tmp_path / "walk.onnx"
    assert run_cli(["export", str(MODELS_DIR / "walk.zip"), "--onnx", str(onnx)], capsys)[0] == 0
    runs = {}
    for src in (str(MODELS_DIR / "walk.zip"), str(onnx)):
        out = tmp_path / Path(src).suffix.strip(".")
        argv = ["eval", src, "--episodes", "1", "--speed", "0.23", "--no-video", "--out", str(out)]
        code, _, err = run_cli(argv, capsys)
        assert code == 0, err
        runs[src] = json.loads((out / "metrics.json").read_text())["per_episode"][0]
    zip_run, onnx_run = runs.values()
    assert zip_run["fell"] == onnx_run["fell"]
    assert onnx_run["distance_m"] == pytest.approx(zip_run["distance_m"], rel=0.01)


def test_export_and_onnx_eval_refuse_what_does_not_fit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    code, _, err = run_cli(["export", str(junk), "--onnx", str(tmp_path / "j.onnx")], capsys)
    assert_one_line_error(code, err, "not a Stable-Baselines3 model zip")
    code, _, err = run_cli(["export", str(MODELS_DIR / "walk.zip"), "--onnx", str(tmp_path / "w.txt")], capsys)
    assert_one_line_error(code, err, "must end in .onnx")
    onnx = tmp_path / "w.onnx"
    assert run_cli(["export", str(MODELS_DIR / "walk.zip"), "--onnx", str(onnx)], capsys)[0] == 0
    side = onnx.with_suffix(".json")
    meta = json.loads(side.read_text())
    meta["env_kwargs"]["task"]["observation"] = ["joint_pos", "joint_vel", "command", "clock"]  # another env
    side.write_text(json.dumps(meta))
    code, _, err = run_cli(["eval", str(onnx), "--episodes", "1", "--no-video", "--out", str(tmp_path / "e")], capsys)
    assert_one_line_error(code, err, "the policy takes 40 observation entries, its env gives 15")
    side.unlink()
    code, _, err = run_cli(["eval", str(onnx), "--no-video", "--out", str(tmp_path / "e")], capsys)
    assert_one_line_error(code, err, "no sidecar w.json")
