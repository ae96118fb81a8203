"""``benchmarks/paired_evals.py``: two evaluations matched episode by episode, the counts and the sign test."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import run_benchmark, write_metrics


def metrics(path: Path, falls: dict[int, bool]) -> str:
    return write_metrics(path, [{"seed": s, "fell": f} for s, f in falls.items()])


def run(monkeypatch: pytest.MonkeyPatch, *argv: str) -> int:
    return run_benchmark(monkeypatch, "paired_evals", *argv)


def test_episodes_are_matched_by_seed_across_parts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # seeds 0-9: the new one survives 0-7, the base 0-4 and 9; the new one is given in two parts
    new_a = metrics(tmp_path / "a.json", {s: s >= 8 for s in range(5)})
    new_b = metrics(tmp_path / "b.json", {s: s >= 8 for s in range(5, 10)})
    base = metrics(tmp_path / "base.json", {s: 5 <= s <= 8 for s in range(10)} | {99: False})
    assert run(monkeypatch, f"{new_a},{new_b}", base) == 0
    row = json.loads(capsys.readouterr().out)
    assert row == {
        "episodes": 10,  # seed 99 is in one evaluation only
        "new_survives": 8,
        "base_survives": 6,
        "both": 5,
        "new_only": 3,
        "base_only": 1,
        "sign_test_p": 0.625,  # 3 against 1 of 4: 2 * (1 + 4) / 16
    }


def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    base = metrics(tmp_path / "base.json", {0: False})
    assert run(monkeypatch, str(tmp_path / "missing.json"), base) == 2
    assert "missing.json: no such metrics file" in capsys.readouterr().err.strip().splitlines()[-1]
    (tmp_path / "bad.json").write_text("{}")
    assert run(monkeypatch, str(tmp_path / "bad.json"), base) == 2
    assert "bad.json: not a biped eval metrics file" in capsys.readouterr().err
    other = metrics(tmp_path / "other.json", {7: False})
    assert run(monkeypatch, other, base) == 2
    err = capsys.readouterr().err
    assert "share no episode seed" in err and "Traceback" not in err
