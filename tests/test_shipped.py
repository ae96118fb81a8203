"""The shipped walking policies are what the docs say they are: small fixed evaluations of ``models/walk.zip`` and
``models/walk_pure.zip``.

The docs report, on the current physics, no fall in 150 nominal episodes at 0.23, 0.5 and 0 m/s with the speed
within 10 % of the command (0.03 m/s at 0), and 105 of 200 fresh 2-N·s pushes survived (seeds 5,000,000 on). Here:
one episode at each speed and the first eight of those pushes, with the bounds set before they were run: no fall
and the speed bound at each speed, at least 2 of the 8 pushes survived (52.5 % gives 4.2 on average; 1 or fewer has
a chance of about 3 %, and the seeds are fixed, so the test gives the same answer every run). The pure policy
(docs/pure.md: the same nominal figures, 114 of 200 pushes): the same speed bounds and at least 2 of the 8 pushes
(57 % gives 4.6 on average; 1 or fewer has a chance of about 1.4 %)."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest

from biped.paths import CONFIG_DIR, MODELS_DIR
from biped.rl.algos import read_model_info, training_config
from biped.rl.config import load_train_config
from biped.rl.evaluate import EVAL_SEED, evaluate

WALK = MODELS_DIR / "walk.zip"
WALK_PURE = MODELS_DIR / "walk_pure.zip"
PUSH_SEED = 5_000_000  # the docs' fresh push seeds


@pytest.mark.parametrize(
    ("model", "speed", "tolerance"),
    [
        pytest.param(model, speed, tolerance, id=f"{name}-{speed:g}")
        for name, model in (("hybrid", WALK), ("pure", WALK_PURE))
        for speed, tolerance in ((0.2308, 0.1 * 0.2308), (0.5, 0.05), (0.0, 0.03))
    ],
)
def test_the_shipped_policy_walks_at_its_commands(model: Path, speed: float, tolerance: float) -> None:
    summary, _, _ = evaluate(model, episodes=1, seed=EVAL_SEED, film_first=False, speed=speed)
    assert summary["fall_rate"] == 0.0
    assert summary["gait"]["walking_speed_mps"] == pytest.approx(speed, abs=tolerance)


@pytest.mark.parametrize(("model", "at_least"), [(WALK, 2), (WALK_PURE, 2)], ids=["hybrid", "pure"])
def test_the_shipped_policy_survives_the_documented_share_of_pushes(model: Path, at_least: int) -> None:
    summary, episodes, _ = evaluate(model, episodes=8, seed=PUSH_SEED, film_first=False, speed=0.2308, push=2.0)
    assert all(len(e.metrics["pushes"]) == 1 and abs(e.metrics["pushes"][0][1]) == 2.0 for e in episodes)
    survived = round(8 * (1.0 - summary["fall_rate"]))
    assert survived >= at_least


@pytest.mark.parametrize(("model", "config"), [(WALK, "walk"), (WALK_PURE, "walk_pure")], ids=["hybrid", "pure"])
def test_the_shipped_policy_is_its_configs_output_at_seed_0(model: Path, config: str) -> None:
    """``models/NAME.zip`` is what ``biped train --config configs/NAME.yaml --seed 0`` trained, with no other option
    that changes the run, at a commit with nothing uncommitted, and the shipped config still says what it trained
    with (robot and gait included): a config changed without training its policy again fails here."""
    info = read_model_info(model)
    assert info.provenance is not None
    argv = shlex.split(info.provenance["command"])
    assert argv[:6] == ["biped", "train", "--config", f"configs/{config}.yaml", "--seed", "0"], argv
    rest = argv[6:]
    assert rest[:1] == ["--out"] and rest[2:] in ([], ["--no-progress"]), argv  # where it wrote, and how it talked
    commit = info.provenance["commit"]
    assert commit is not None and not commit.endswith("-dirty")
    assert training_config(info, str(model)) == load_train_config(CONFIG_DIR / f"{config}.yaml").pinned()
