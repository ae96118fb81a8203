"""``biped robustness``: the grid, its outputs, reproducibility with a seed, and one-line errors."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from biped.paths import MODELS_DIR
from biped.robustness.conditions import FAMILIES, NOMINAL, grid
from biped.robustness.report import breaking_levels
from test_cli_rl import assert_one_line_error, run_cli


def test_the_default_grid_has_six_families_or_more_of_three_levels() -> None:
    cells = grid()
    assert cells[0] == NOMINAL and len(FAMILIES) >= 6 and all(len(f.levels) >= 3 for f in FAMILIES)
    assert len(cells) == 1 + sum(len(f.levels) for f in FAMILIES)
    # each cell changes one thing from the nominal condition
    for c in cells[1:]:
        changed = [c.terrain is not None, c.friction != NOMINAL.friction, c.perturbation != NOMINAL.perturbation]
        assert sum(changed) == 1, c.label
    assert {c.terrain for c in cells if c.family == "stairs_down"} == {
        "stairs:-0.01:0.25",
        "stairs:-0.02:0.25",
        "stairs:-0.03:0.25",
    }


def test_a_small_suite_writes_its_table_and_repeats_it_with_the_same_seed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [
        "robustness",
        "--controller",
        "spline",
        "--controller",
        str(MODELS_DIR / "walk.zip"),
        "--families",
        "push,payload",
        "--episodes",
        "1",
        "--duration",
        "8",
        "--workers",
        "2",
        "--no-progress",
    ]
    code, out, err = run_cli([*argv, "--out", str(tmp_path / "a")], capsys)
    assert code == 0, err
    rows = list(csv.DictReader((tmp_path / "a" / "robustness.csv").open()))
    assert len(rows) == 2 * 7 and {r["controller"] for r in rows} == {"spline", "walk"}
    nominal = [r for r in rows if r["family"] == "nominal"]
    assert all(r["survived"] == "1" and float(r["speed_mps"]) > 0.1 for r in nominal)
    pushed = {
        float(r["level"]): int(r["survived"]) for r in rows if r["controller"] == "spline" and r["family"] == "push"
    }
    assert pushed[3.0] == 0  # the spline walk alone does not survive 3 N·s (0 of 6 in docs/ROBUSTNESS.md)
    data = json.loads((tmp_path / "a" / "robustness.json").read_text())
    heavy = [c for c in data["cells"] if c["family"] == "payload" and c["level"] == 2.0 and c["controller"] == "spline"]
    assert heavy[0]["per_episode"][0]["energy_j"] > 0
    assert (tmp_path / "a" / "robustness.png").stat().st_size > 10_000
    assert "Where each controller starts to fall" in out
    # the pushes again on one process, with the policy given as a run folder named walk (its best model is walk.zip)
    run = tmp_path / "runs" / "walk"
    (run / "eval").mkdir(parents=True)
    shutil.copy(MODELS_DIR / "walk.zip", run / "eval" / "best_model.zip")
    argv[4], argv[6] = str(run), "push"
    code, _, err = run_cli([*argv, "--workers", "1", "--out", str(tmp_path / "b")], capsys)
    assert code == 0, err
    again = list(csv.DictReader((tmp_path / "b" / "robustness.csv").open()))
    assert again == [r for r in rows if r["family"] in ("nominal", "push")] and len(again) == 2 * 4
    setup = json.loads((tmp_path / "b" / "robustness.json").read_text())["setup"]
    assert setup["controllers"]["walk"] == str(run / "eval" / "best_model.zip")


def test_breaking_level_is_the_mildest_level_with_a_fall() -> None:
    cells = [
        {"controller": "x", "family": "push", "level": v, "survived": s, "episodes": 2}
        for v, s in ((1.0, 2), (2.0, 1), (3.0, 0))
    ]
    assert breaking_levels(cells, ["x"])["push"]["x"] == "2 N·s (1/2 survived)"
    cells = [dict(c, survived=2) for c in cells]
    assert breaking_levels(cells, ["x"])["push"]["x"] == "none up to 3 N·s"


def test_two_controllers_of_one_name_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    given = []
    for run in ("s0", "s1"):  # two runs' best models: both files are best_model.zip
        (tmp_path / run).mkdir()
        given += ["--controller", str(shutil.copy(MODELS_DIR / "walk.zip", tmp_path / run / "best_model.zip"))]
    code, _, err = run_cli(["robustness", *given, "--out", str(tmp_path / "r")], capsys)
    assert_one_line_error(code, err, "two controllers would be named 'best_model'")
    assert not (tmp_path / "r").exists()


def test_a_subset_of_families_plays_the_suites_episodes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from biped.robustness import runner

    seen: list[runner.Task] = []

    class StopError(Exception):
        pass

    def record(tasks: list[runner.Task], *_: object, **__: object) -> object:
        seen.extend(tasks)
        raise StopError  # the cells' seeds are all this test needs, not their episodes

    monkeypatch.setattr(runner, "run_grid", record)
    with pytest.raises(StopError):
        argv = ["robustness", "--controller", "spline", "--families", "payload,push", "--out", str(tmp_path / "r")]
        run_cli(argv, capsys)
    whole = {c.label: i for i, c in enumerate(grid())}
    assert [t.condition.label for t in seen][:2] == ["nominal", "payload 0.5 kg"]  # in the order asked
    assert all(t.cell == whole[t.condition.label] for t in seen)  # seeded by the whole grid's index


@pytest.mark.parametrize(
    ("extra", "field"),
    [(["--families", "lava"], "unknown family 'lava'"), (["--controller", "nope.zip"], "nope.zip: no such model file")],
)
def test_bad_suite_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], field: str
) -> None:
    code, _, err = run_cli(["robustness", *extra, "--out", str(tmp_path / "r")], capsys)
    assert_one_line_error(code, err, field)
    assert not (tmp_path / "r").exists()
