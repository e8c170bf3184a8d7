"""What a new user meets on the command line: errors that name the option and the extra to install,
defaults that work, progress while a slow mission runs, bench tables worded for one trial."""

from __future__ import annotations

import importlib.util
import io
import sys
from pathlib import Path

import pytest

from house_fixtures import HOUSES_DIR
from interpomdp.cli import main
from interpomdp.eval.report import table_markdown
from interpomdp.eval.runner import run_episode
from interpomdp.world.houses import load_grid


def _error(argv, capsys, tmp_path, monkeypatch) -> str:
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("interpomdp: error:") and "Traceback" not in err and err.count("\n") == 1
    return err


@pytest.mark.parametrize(("argv", "says"), [
    (["run", "--num-targets", "0"], "--num-targets must be at least 1, got 0"),
    (["run", "--targets", "Apple,Apple"], "--targets names a type twice"),
    (["bench", "--generate", "1", "--num-targets", "0"], "--num-targets must be at least 1"),
])
def test_errors_name_the_option(argv, says, capsys, tmp_path, monkeypatch):
    err = _error(argv, capsys, tmp_path, monkeypatch)
    assert says in err and "num_targets" not in err


def _missing(monkeypatch, *names):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name in names else real(name, *a))


def test_an_mp4_without_the_video_extra_names_the_extra_before_the_run(capsys, tmp_path, monkeypatch):
    _missing(monkeypatch, "imageio_ffmpeg")
    err = _error(["run", "--render", "run.mp4"], capsys, tmp_path, monkeypatch)
    assert "pip install 'interpomdp[video]'" in err
    assert not (tmp_path / "run.mp4").exists()


def test_a_dask_cluster_without_the_cluster_extra_names_the_extra(capsys, tmp_path, monkeypatch):
    _missing(monkeypatch, "distributed", "dask")
    err = _error(["bench", "--generate", "1", "--trials", "1", "--workers", "2", "--out", "b"],
                 capsys, tmp_path, monkeypatch)
    assert "pip install 'interpomdp[cluster]'" in err
    assert not (tmp_path / "b" / "episodes.jsonl").exists()


def test_training_without_torch_gives_the_cpu_first_install_before_any_work(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "interpomdp.knowledge.gatv2", None)  # as without torch
    monkeypatch.setattr("interpomdp.knowledge.learned.generated_houses", None)  # never reached
    err = _error(["relations", "train", "--out", "m.npz"], capsys, tmp_path, monkeypatch)
    assert "pip install torch==2.13.0 && pip install 'interpomdp[learned]'" in err


@pytest.mark.skipif(not HOUSES_DIR.exists(), reason=f"{HOUSES_DIR} not found")
def test_house_validate_takes_a_folder(capsys):
    assert main(["house", "validate", str(HOUSES_DIR)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(list(HOUSES_DIR.glob("*.json"))) and all(": ok" in line for line in out)


def test_house_render_writes_house_png_by_default(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["house", "render", "--generate", "3"]) == 0
    assert (tmp_path / "house.png").read_bytes()[:4] == b"\x89PNG"


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_mission_shows_its_steps_on_a_terminal_and_nothing_elsewhere(monkeypatch, capsys):
    grid = load_grid()
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    shown = run_episode(grid, "greedy", 0, progress=True)
    assert "greedy on generated-12: step" in terminal.getvalue()
    assert "targets found" in terminal.getvalue()
    monkeypatch.undo()
    quiet = run_episode(grid, "greedy", 0, progress=True)  # stderr is pytest's capture: no terminal
    assert capsys.readouterr().err == ""
    assert quiet.result["total"] == shown.result["total"]  # counting changes nothing


def _record(trial: int, steps: int) -> dict:
    target = {"type": "Apple", "found": True, "nav_steps": steps, "collisions": 0, "detections": 2}
    return {"house_ref": "h", "house": "h", "trial": trial, "method": "oracle", "targets": [target],
            "total": {k: target[k] for k in ("nav_steps", "collisions", "detections")},
            "success": True, "decisions": 1, "planning_time_s": 0.3, "wall_time_s": 1.0}


def test_a_table_of_one_trial_says_so_and_shows_no_spread():
    one = table_markdown([_record(0, 10)], ["oracle"], 1)
    assert "1 trial each." in one and "±" not in one.split("mean ± std")[0]
    assert "| 10.0 |" in one and "± 0.0" not in one
    assert "Oracle" in one.split("Planning time / decision:")[1]  # why its planning time is long
    two = table_markdown([_record(0, 10), _record(1, 20)], ["oracle"], 1)
    assert "2 trials each." in two and "15.0 ± 7.1" in two


@pytest.mark.skipif(not HOUSES_DIR.exists(), reason=f"{HOUSES_DIR} not found")
def test_a_clean_bench_leaves_no_lock_file(tmp_path):
    house = HOUSES_DIR / "zgao_houses_20_house_1.json"
    out = tmp_path / "bench"
    assert main(["bench", "--houses", str(house), "--trials", "1", "--methods", "oracle",
                 "--no-progress", "--out", str(out)]) == 0
    assert (out / "table.md").exists() and not (out / ".lock").exists()


def test_the_quick_start_leaves_no_untracked_files():
    ignored = (Path(__file__).parents[1] / ".gitignore").read_text().split()
    for name in ("/run.html", "/run.jsonl", "*.png", "*.gif"):
        assert name in ignored
