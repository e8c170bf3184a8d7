"""``interpomdp relations eval | query | train`` end to end through the CLI entry point."""

from __future__ import annotations

import json

import pytest

from interpomdp.cli import main
from interpomdp.knowledge.learned import training_available  # noqa: F401 (a skipif condition)
from interpomdp.world.generator import generate_house


@pytest.fixture(scope="module")
def house_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("houses") / "generated-7.json"
    path.write_text(json.dumps(generate_house(7)))
    return path


def test_eval_json_reports_accuracy_and_the_uniform_baseline(house_file, capsys):
    assert main(["relations", "eval", "--houses", str(house_file), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["backend"] == "commonsense" and out["houses"] == 1 and out["n"] > 0
    for key in ("top1", "top3", "mrr"):
        assert 0.0 <= out[key] <= 1.0
        assert out[f"uniform_{key}"] > 0.0
    assert out["top3"] >= out["top1"]


def test_eval_text_and_folder_of_houses(house_file, capsys):
    assert main(["relations", "eval", "--houses", str(house_file.parent)]) == 0
    text = capsys.readouterr().out
    assert "top-3" in text and "uniform" in text and "houses   1 (" in text


def test_eval_default_houses_from_environment(house_file, monkeypatch, capsys):
    monkeypatch.setenv("INTERPOMDP_HOUSES", str(house_file.parent))
    assert main(["relations", "eval", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["houses"] == 1


def test_eval_without_real_houses_uses_unseen_generated_ones(monkeypatch, tmp_path, capsys):
    monkeypatch.delenv("INTERPOMDP_HOUSES", raising=False)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("interpomdp.commands.relations.EVAL_GENERATED_SEEDS", range(10_000, 10_002))
    assert main(["relations", "eval", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["houses"] == 2 and out["source"].startswith("generated houses 10000-10001")


@pytest.mark.parametrize("argv, message", [
    (["relations", "eval", "--houses", "/no/such/house.json"], "no such house file or folder"),
    (["relations", "eval", "--model", "x.pt"], "only for --backend learned"),
    (["relations", "query", "Mugg", "--furniture", "Sofa"], "unknown target type 'Mugg'"),
])
def test_bad_arguments_are_one_line_errors(argv, message, capsys):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_query_prints_the_most_likely_places(capsys):
    assert main(["relations", "query", "Mug", "--furniture", "Sofa", "CounterTop", "Bed"]) == 0
    out = capsys.readouterr().out
    assert out.index("CounterTop") < out.index("Sofa")
    assert "room: Kitchen" in out


@pytest.mark.skipif("not training_available()", reason="torch / torch-geometric missing")
def test_train_then_eval_the_learned_backend(house_file, tmp_path, capsys):
    out = tmp_path / "relations.npz"
    argv = ["relations", "train", "--out", str(out), "--houses", str(house_file),
            "--relations", "20", "--epochs", "2", "--batch-size", "8", "--features", "words",
            "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["relations"] == 20 and out.is_file()
    assert main(["relations", "eval", "--backend", "learned", "--model", str(out),
                 "--houses", str(house_file), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n"] > 0


@pytest.mark.parametrize("typed, meant", [("Eggg", "Egg"), ("egg", "Egg"), ("Pilow", "Pillow")])
@pytest.mark.parametrize("backend", ["commonsense", "procthor-tables"])
def test_query_of_a_mistyped_type_is_refused_with_a_suggestion(typed, meant, backend, capsys):
    assert main(["relations", "query", typed, "--furniture", "Sofa", "--backend", backend]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"unknown target type {typed!r}" in err, err
    assert f"did you mean {meant!r}?" in err and backend in err


@pytest.mark.parametrize("backend", ["commonsense", "procthor-tables"])
def test_query_of_a_long_unknown_name_is_shown_shortened(backend, capsys):
    assert main(["relations", "query", "Q" * 10_000, "--furniture", "Sofa", "--backend", backend]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "QQQ" in err and len(err) < 300


@pytest.mark.parametrize("top", ["0", "-3"])
def test_query_top_below_one_is_refused(top, capsys):
    assert main(["relations", "query", "Mug", "--furniture", "Sofa", "--top", top]) == 1
    assert f"--top must be at least 1, got {top}" in capsys.readouterr().err


def test_query_top_limits_the_places_and_the_rooms(capsys):
    assert main(["relations", "query", "Mug", "--furniture", "Sofa", "Bed", "CounterTop",
                 "--top", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    on, room = (next(line for line in lines if line.strip().startswith(k)) for k in ("on:", "room:"))
    assert on.count(",") == 1 and room.count(",") == 1 and "Kitchen" in room


@pytest.mark.parametrize("case", ["a folder", "under a file", "unwritable"])
def test_train_out_is_checked_before_training(case, tmp_path, capsys):
    import time

    afile = tmp_path / "afile"
    afile.write_text("keep me")
    out = {"a folder": tmp_path, "under a file": afile / "model.pt",
           "unwritable": "/proc/interpomdp-model.pt"}[case]
    message = {"a folder": "is a folder", "under a file": "lies under the file",
               "unwritable": "cannot write in /proc"}[case]
    t0 = time.monotonic()
    assert main(["relations", "train", "--out", str(out), "--generated", "1"]) == 1
    assert time.monotonic() - t0 < 5.0  # no training ran
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err and message in err, err
    assert afile.read_text() == "keep me"
