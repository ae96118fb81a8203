"""``benchmarks/push_teacher.py``, the pipeline behind the shipped walking policy: its anchors are the policy's own
mean actions on the observations it met, a distillation on them alone leaves the actor where it was, and bad input
is one line and exit 2."""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from biped.paths import MODELS_DIR

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "push_teacher.py"
WALK = str(MODELS_DIR / "walk.zip")


def teacher() -> ModuleType:
    spec = importlib.util.spec_from_file_location("push_teacher", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_anchors_hold_the_policys_own_actions_and_distilling_on_them_changes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pt = teacher()
    out = tmp_path / "anchors.npz"
    args = argparse.Namespace(
        model=WALK, speeds=[0.5], episodes=1, seed=6_000_000, randomize=True, anchor_every=50, out=str(out)
    )
    assert pt.anchors(args) == 0
    data = np.load(out)
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["pairs"] == len(data["obs"]) == 20  # 1000 control steps, every 50th
    assert summary["falls"] == 0 and summary["episodes_log"][0]["speed"] == 0.5
    assert (data["kind"] == 0).all() and data["target"].shape == (20, 7)
    _, _, actor = pt.sbx_actor(WALK)
    np.testing.assert_allclose(actor(data["obs"]), data["target"], atol=1e-6)  # the policy's mean, unclipped

    capsys.readouterr()
    student = tmp_path / "student.zip"
    dargs = argparse.Namespace(
        model=WALK,
        data=[str(out)],
        epochs=1,
        batch=16,
        lr=1e-7,  # Adam's first steps are about lr whatever the gradient: tiny, so the actor stays
        planned_weight=5.0,
        walk_weight=5.0,
        seed=0,
        out=str(student),
    )
    assert pt.distill(dargs) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines() if x.startswith("{")]
    before = next(x["loss_before"] for x in lines if "loss_before" in x)
    after = next(x["loss_after"] for x in lines if "loss_after" in x)
    assert before == 0.0 and after < 1e-6  # targets the actor already meets: nothing to learn
    _, _, taught = pt.sbx_actor(str(student))  # a walking-task SBX policy zip again, the regressed actor in it
    np.testing.assert_allclose(taught(data["obs"]), data["target"], atol=1e-3)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["anchors", WALK, "--speeds", "0.7", "--out", "x.npz"], "command.high (0.7 m/s) must be <="),
        (["anchors", WALK, "--speeds", "-1", "--out", "x.npz"], "--speeds"),
        (["anchors", str(MODELS_DIR / "ddpg_paper.zip"), "--speeds", "0.2", "--out", "x.npz"], "not a walking-task"),
        (["distill", WALK, "missing.npz", "--out", "s.zip"], "missing.npz: no such data file"),
        (["collect", WALK, "--impulse", "2", "1", "--out", "x.npz"], "--impulse"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    pt = teacher()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [str(SCRIPT), *argv])
    try:
        code = pt.main()
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err.strip().splitlines()[-1] and "Traceback" not in err
    assert not list(tmp_path.iterdir())  # nothing written
