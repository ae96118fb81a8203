"""``benchmarks/push_teacher.py``, the pipeline behind the shipped walking policy: its anchors are the policy's own
mean actions on the observations it met, a distillation on them alone leaves the actor where it was, ``fit``
measures a policy's error on such pairs, pruning keeps only the offsets that survival needs, a warm plan that still
survives is kept, lessons are averaged only where their mean survives, the replanning teacher labels the states an
acting student reaches, and bad input is one line and exit 2."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from types import ModuleType, SimpleNamespace

import numpy as np
import pytest

from biped.paths import MODELS_DIR
from conftest import BENCHMARKS, load_benchmark

SCRIPT = BENCHMARKS / "push_teacher.py"
WALK = str(MODELS_DIR / "walk.zip")


def teacher() -> ModuleType:
    return load_benchmark("push_teacher")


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
    # the policy's mean, unclipped, one observation at a time as anchors computes it (a batch differs in float32's
    # last bits)
    np.testing.assert_allclose(np.concatenate([actor(o) for o in data["obs"]]), data["target"], atol=1e-6)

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

    # fit: the policy meets its own anchors exactly; a policy with every action moved by 0.1 misses by 0.1**2
    table = tmp_path / "fit.json"
    assert pt.fit(argparse.Namespace(model=WALK, data=[str(out)], out=str(table))) == 0
    (row,) = json.loads(table.read_text())["fit"]
    assert row == {"data": str(out), "kind": "walk", "pairs": 20, "mse": 0.0}
    shifted = tmp_path / "shifted.npz"
    np.savez(shifted, obs=data["obs"], target=data["target"] + 0.1, kind=data["kind"])
    assert pt.fit(argparse.Namespace(model=WALK, data=[str(shifted)], out=str(table))) == 0
    assert json.loads(table.read_text())["fit"][0]["mse"] == pytest.approx(0.01, abs=1e-5)


def test_pruning_keeps_only_the_offsets_that_survival_needs() -> None:
    """A judge under which the robot stands only if hip offset 0 of segment 1 is at least 0.3 and the knee's of
    segment 0 at most -0.2: pruning a noisy survivor leaves exactly those two entries, as they were, and the
    rollouts it returns are those of the last survivor."""
    pt = teacher()
    rng = np.random.default_rng(0)
    mu = rng.normal(0.0, 0.3, (4, 3))
    mu[1, 0], mu[0, 1] = 0.45, -0.35
    judged, tried = 10, []

    def judge(cand: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = cand[0]
        tried.append(c.copy())
        stands = c[1, 0] >= 0.3 and c[0, 1] <= -0.2
        return np.array([judged if stands else 3]), np.full((1, 2, 5), len(tried), np.float32), c[None].copy()

    o0, t0 = np.zeros((1, 2, 5), np.float32), mu[None].copy()
    pruned, o, t, tries = pt.prune(mu.copy(), o0, t0, judge, judged)
    expected = np.zeros_like(mu)
    expected[1, 0], expected[0, 1] = 0.45, -0.35
    np.testing.assert_array_equal(pruned, expected)
    assert tries == len(tried) and tries <= mu.shape[0] + mu.size
    last_survivor = max(i for i, c in enumerate(tried, 1) if c[1, 0] >= 0.3 and c[0, 1] <= -0.2)
    assert o[0, 0, 0] == last_survivor  # the lesson's rollouts are the pruned candidate's, not the first ones
    np.testing.assert_array_equal(t[0], pruned)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["anchors", WALK, "--speeds", "0.7", "--out", "x.npz"], "command.high (0.7 m/s) must be <="),
        (["anchors", WALK, "--speeds", "-1", "--out", "x.npz"], "--speeds"),
        (["anchors", str(MODELS_DIR / "ddpg_paper.zip"), "--speeds", "0.2", "--out", "x.npz"], "not a walking-task"),
        (["distill", WALK, "missing.npz", "--out", "s.zip"], "missing.npz: no such data file"),
        (["fit", WALK, "missing.npz", "--out", "f.json"], "missing.npz: no such data file"),
        (["collect", WALK, "--impulse", "2", "1", "--out", "x.npz"], "--impulse"),
        (["dagger", WALK, "--blend", "0.9", "0.2", "--out", "x.npz"], "--blend"),
        (["dagger", WALK, "--blend", "1.5", "--out", "x.npz"], "--blend"),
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


@pytest.mark.parametrize("cmd", ["fit", "distill"])
def test_data_of_another_observation_width_is_one_line_and_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], cmd: str
) -> None:
    pt = teacher()
    narrow = tmp_path / "narrow.npz"
    np.savez(narrow, obs=np.zeros((3, 5), np.float32), target=np.zeros((3, 7)), kind=np.zeros(3, np.int8))
    out = tmp_path / ("f.json" if cmd == "fit" else "s.zip")
    monkeypatch.setattr(sys, "argv", [str(SCRIPT), cmd, WALK, str(narrow), "--out", str(out)])
    assert pt.main() == 2
    err = capsys.readouterr().err
    assert "narrow.npz: observations of 5 entries" in err.strip().splitlines()[-1] and "Traceback" not in err
    assert not out.exists()


class Tilt:
    """A toy of the pushed walk for the teacher's loops: a tilt ``x`` that grows by 10 % a control step unless the
    first action pushes it back (``x ← 1.1·x − 0.3·a``), a fall at ``|x| > 2``, a push that sets it to 1 at
    ``t0``, an episode of 3 s. MODEL's mean action is zero: it falls after every push."""

    n_actions, control_dt, t0, horizon = 1, 0.02, 0.1, 3.0

    def __init__(self) -> None:
        self.sim = SimpleNamespace(time=0.0)
        self.pusher = SimpleNamespace(pushes=[SimpleNamespace(t0=self.t0, impulse=2.0)])
        self.x, self.pushed = 0.0, False

    def reset(self, seed: int) -> tuple[np.ndarray, dict[str, float]]:
        self.sim.time, self.x, self.pushed = 0.0, 0.0, False
        return np.array([self.x], np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, float]]:
        self.sim.time += self.control_dt
        if not self.pushed and self.sim.time >= self.t0 - 1e-9:
            self.x, self.pushed = 1.0, True
        self.x = 1.1 * self.x - 0.3 * float(action[0])
        ended = self.sim.time >= self.horizon - 1e-9
        return np.array([self.x], np.float32), 0.0, abs(self.x) > 2.0, ended, {}


class StandStill:
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((np.atleast_2d(obs).shape[0], 1))


def search_args(**kw: object) -> argparse.Namespace:
    base: dict[str, object] = dict(
        model="toy",
        scenarios=2,
        seed=0,
        impulse=[2.0],
        population=16,
        iterations=6,
        min_iterations=1,
        sigma=0.5,
        segments=3,
        segment_steps=4,
        replicas=1,
        action_noise=0.0,
        prune=False,
        judged_steps=20,
        anchor_every=1,
    )
    return argparse.Namespace(**{**base, **kw})


def test_a_warm_plan_that_still_survives_is_kept_without_a_search() -> None:
    pt = teacher()
    env = Tilt()
    env.reset(seed=0)
    env.x = 1.0
    warm = np.full((3, 1), 0.6)
    spent, o, t, plan = pt.search(
        env, np.array([1.0], np.float32), StandStill(), search_args(), np.random.default_rng(0), warm
    )
    assert spent == 1 and plan is not None and o is not None and t is not None
    np.testing.assert_array_equal(plan, warm)
    np.testing.assert_allclose(t[:12, 0], 0.6)  # its rollout's targets: the mean (0) plus the warm offsets
    spent, _, _, plan = pt.search(
        env, np.array([1.0], np.float32), StandStill(), search_args(), np.random.default_rng(0)
    )
    assert spent > 1 and plan is not None and plan.any()  # from zero, the same state needs a search


@pytest.mark.parametrize("blend", [1.0, 0.0])
def test_dagger_labels_the_states_the_acting_student_reaches(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, blend: float
) -> None:
    """With the whole plan acting (blend 1) the replanning teacher saves every push; with MODEL alone acting
    (blend 0) it falls, and every state it passed through on the way is labelled with the push-back that a plan
    from there asks for (MODEL's own action there is 0)."""
    pt = teacher()
    monkeypatch.setattr(pt, "sbx_actor", lambda path: (None, {}, StandStill()))
    monkeypatch.setattr(pt, "make_env", lambda kw, impulse: Tilt())
    out = tmp_path / "dagger.npz"
    assert pt.dagger(search_args(replans=12, blend=[blend], out=str(out))) == 0
    data, summary = np.load(out), json.loads(out.with_suffix(".json").read_text())
    assert summary["replanned"] == 2 and summary["policy_survives"] == summary["not_found"] == 0
    walk = data["kind"] == 0
    assert walk.sum() == 2 * 5 and not data["target"][walk].any()  # 5 steps to the push, MODEL's zero action
    labels, states = data["target"][data["kind"] == 3, 0], data["obs"][data["kind"] == 3, 0]
    assert labels[0] > 0  # right after the push: push back
    if blend == 1.0:
        assert summary["replanned_stood"] == 2
        assert all(r["replans"] >= 1 for r in summary["scenarios_log"])
    else:
        assert summary["replanned_stood"] == 0
        assert (labels > 0).all()  # tilted further and further, it is told to push back at every step
        assert states.max() > 1.5  # it got far from where the push left it, and was labelled there too


@pytest.mark.parametrize(("second", "expected", "count"), [(0.4, 0.5, 2), (-0.6, 0.6, 1)])
def test_lessons_are_averaged_only_when_their_mean_survives(
    monkeypatch: pytest.MonkeyPatch, second: float, expected: float, count: int
) -> None:
    """A first lesson of 0.6 and a second search that finds ``second``: their mean (0.5) is kept when it still
    pushes the toy back, the first lesson when the mean (0) lets it fall."""
    pt = teacher()
    env = Tilt()
    env.reset(seed=0)
    env.x = 1.0
    first = np.full((3, 1), 0.6)
    monkeypatch.setattr(pt, "search", lambda *a, **k: (5, None, None, np.full((3, 1), second)))
    o0, t0 = np.zeros((20, 1), np.float32), np.full((20, 1), 0.6)  # the first lesson's pairs
    args = search_args(lessons=2)
    spent, _, t, plan, n = pt.averaged(
        env, np.array([1.0], np.float32), StandStill(), args, np.random.default_rng(0), (o0, t0, first)
    )
    assert spent == 5 + 1 and n == count
    np.testing.assert_allclose(plan, expected)
    np.testing.assert_allclose(t[:12, 0], expected)  # the pairs are the kept lesson's rollout


def lessons_file(path: Path, rng: np.random.Generator, pushes: int) -> None:
    """Pairs in ``collect``'s layout (3 replicas) whose targets depend on the steps since the push alone: 5 walk
    pairs (target 0), then a lesson of 3 rollouts of 40 steps (target sin(steps/6)), per push; random observations."""
    kind, target = [], []
    for _ in range(pushes):
        kind += [0] * 5 + [2] * 120
        target += [0.0] * 5 + list(np.sin(np.tile(np.arange(40), 3) / 6.0))
    n = len(kind)
    np.savez(
        path,
        obs=rng.normal(size=(n, 4)).astype(np.float32),
        target=np.array(target)[:, None],
        kind=np.array(kind, np.int8),
    )
    path.with_suffix(".json").write_text(json.dumps({"search": {"replicas": 3}}))


def test_steps_since_the_push_are_read_from_the_layout(tmp_path: Path) -> None:
    pt = teacher()
    lessons_file(tmp_path / "a.npz", np.random.default_rng(0), 2)
    since = pt.steps_since_push(str(tmp_path / "a.npz"), np.load(tmp_path / "a.npz")["kind"])
    expected = np.r_[[-1.0] * 5, np.tile(np.arange(40.0), 3)]
    np.testing.assert_array_equal(since, np.r_[expected, expected])


def test_generalize_learns_what_the_time_since_the_push_explains(tmp_path: Path) -> None:
    """Targets that only the time since the push explains: with it, held-out lessons are fitted; without it, the
    error stays near the targets' variance (about 0.5)."""
    pt = teacher()
    rng = np.random.default_rng(0)
    lessons_file(tmp_path / "train.npz", rng, 4)
    lessons_file(tmp_path / "held.npz", rng, 1)
    errors = {}
    for use in (True, False):
        out = tmp_path / f"g{use}.json"
        args = argparse.Namespace(
            data=[str(tmp_path / "train.npz")],
            heldout=str(tmp_path / "held.npz"),
            time_since_push=use,
            hidden=[32],
            epochs=150,
            batch=64,
            lr=3e-3,
            planned_weight=5.0,
            walk_weight=5.0,
            seed=0,
            out=str(out),
        )
        assert pt.generalize(args) == 0
        rows = json.loads(out.read_text())["fit"]
        errors[use] = next(r["mse"] for r in rows if r["set"] == "heldout" and r["kind"] == "planned")
    assert errors[True] < 0.05 < 0.3 < errors[False]


def test_agree_compares_two_independent_lessons_from_one_state(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pt = teacher()
    monkeypatch.setattr(pt, "sbx_actor", lambda path: (None, {}, StandStill()))
    monkeypatch.setattr(pt, "make_env", lambda kw, impulse: Tilt())
    out = tmp_path / "agree.json"
    assert pt.agree(search_args(scenarios=3, out=str(out))) == 0
    summary = json.loads(out.read_text())
    assert summary["two_lessons"] == 3 and summary["mean_survives"] == 3  # both push back: so does their mean
    for row in summary["scenarios_log"]:
        a, b = row["rms"]
        assert a > 0 and b > 0 and row["rms_difference"] > 0  # two searches, two different lessons
        assert -1.0 <= row["correlation"] <= 1.0


def test_steps_since_the_push_of_anchors_are_all_walk(tmp_path: Path) -> None:
    pt = teacher()
    kind = np.zeros(4, np.int8)
    (tmp_path / "anchors.json").write_text(json.dumps({"pairs": 4}))  # an anchors summary: no search in it
    np.testing.assert_array_equal(pt.steps_since_push(str(tmp_path / "anchors.npz"), kind), -1.0)


@pytest.mark.parametrize("search_seed", [7, None])
def test_a_search_seed_gives_alike_states_alike_lessons(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, search_seed: int | None
) -> None:
    """Two pushes of the toy reach the same state: with ``--search-seed`` their lessons are the same, without it
    each search draws its own noise and finds another."""
    pt = teacher()
    monkeypatch.setattr(pt, "sbx_actor", lambda path: (None, {}, StandStill()))
    monkeypatch.setattr(pt, "make_env", lambda kw, impulse: Tilt())
    out = tmp_path / "lessons.npz"
    assert pt.collect(search_args(lessons=1, search_seed=search_seed, out=str(out))) == 0
    data = np.load(out)
    first, second = np.split(data["target"][data["kind"] == 2, 0], 2)
    assert np.array_equal(first, second) == (search_seed is not None)


def test_generalize_on_data_of_two_widths_is_one_line_and_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    pt = teacher()
    lessons_file(tmp_path / "wide.npz", np.random.default_rng(0), 1)  # 4 entries
    np.savez(
        tmp_path / "narrow.npz", obs=np.zeros((3, 5), np.float32), target=np.zeros((3, 1)), kind=np.zeros(3, np.int8)
    )
    out = tmp_path / "g.json"
    argv = [str(SCRIPT), "generalize", str(tmp_path / "wide.npz"), "--heldout", str(tmp_path / "narrow.npz")]
    monkeypatch.setattr(sys, "argv", [*argv, "--out", str(out)])
    assert pt.main() == 2
    err = capsys.readouterr().err
    assert "narrow.npz: observations of 5 entries" in err.strip().splitlines()[-1] and "Traceback" not in err
    assert not out.exists()


def test_pairs_are_weighted_by_kind_in_one_rule_for_distill_and_generalize() -> None:
    pt = teacher()
    kind = np.array([pt.WALK, pt.OWN, pt.PLANNED, pt.REPLANNED], np.int8)
    w = pt.pair_weights(kind, argparse.Namespace(planned_weight=5.0, walk_weight=2.0))
    np.testing.assert_array_equal(w, [2.0, 1.0, 5.0, 5.0])
    target = np.zeros((4, 2))
    pred = np.array([[1.0, 1.0], [0.0, 0.0], [0.0, 2.0], [0.0, 0.0]])  # squared errors per pair: 2, 0, 4, 0
    assert pt.weighted_mse(pred, target, w) == pytest.approx((2 * 2 + 5 * 4) / (13 * 2))
