"""benchmarks/paired.py: two bench runs' episodes paired on (method, house, trial)."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "paired.py"


def _run(folder: Path, rows: list[tuple[str, str, int, bool, int, int, int]]) -> Path:
    folder.mkdir()
    with open(folder / "episodes.jsonl", "w") as out:
        for method, house, trial, success, steps, detections, collisions in rows:
            total = {"nav_steps": steps, "detections": detections, "collisions": collisions}
            out.write(json.dumps({"method": method, "house_ref": f"houses/{house}.json", "house": house,
                                  "trial": trial, "success": success, "total": total,
                                  "targets": [total], "decisions": 1, "planning_time_s": 0.1}) + "\n")
    return folder


def test_each_methods_episodes_are_paired_on_house_and_trial(tmp_path, capsys):
    before = _run(tmp_path / "a", [
        ("greedy", "h1", 0, True, 100, 5, 2), ("greedy", "h1", 1, True, 80, 4, 0),
        ("greedy", "h2", 0, False, 300, 9, 4), ("random", "h1", 0, True, 50, 3, 1)])
    after = _run(tmp_path / "b", [  # another order: pairing is by key
        ("greedy", "h2", 0, True, 200, 9, 3), ("greedy", "h1", 0, True, 90, 5, 2),
        ("greedy", "h1", 1, True, 80, 4, 0), ("random", "h9", 0, True, 1, 1, 1)])
    main = runpy.run_path(str(SCRIPT))["main"]
    assert main([str(before), str(after), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    greedy = rows["greedy"]
    assert greedy["episodes"] == 3 and greedy["unpaired"] == 0 and greedy["same_totals"] == 1
    assert greedy["nav_steps"][0] == pytest.approx((-10 + 0 - 100) / 3, abs=1e-3)
    assert greedy["success"][0] == pytest.approx(100 / 3, abs=1e-3)
    assert greedy["collisions"][0] == pytest.approx(-1 / 3, abs=1e-3)
    assert rows["random"]["episodes"] == 0 and rows["random"]["unpaired"] == 2
    with pytest.raises(SystemExit, match="oracle"):
        main([str(before), str(after), "--methods", "oracle"])
    with pytest.raises(SystemExit, match=r"no episodes\.jsonl"):
        main([str(tmp_path / "missing"), str(after)])
