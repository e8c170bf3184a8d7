"""``interpomdp run``: argument mistakes are one-line errors found before the episode runs."""

from __future__ import annotations

import pytest

from interpomdp.cli import main
from interpomdp.knowledge.learned import SHIPPED_MODEL


@pytest.fixture
def no_episode(monkeypatch):
    """Fail the test if an episode starts: every check must come before it."""

    def refuse(*args, **kwargs):
        raise AssertionError("the episode ran before the arguments were checked")

    monkeypatch.setattr("interpomdp.commands.run.run_episode", refuse)


@pytest.mark.parametrize("argv, message", [
    (["--seed", "-5"], "--seed must be a non-negative integer, got -5"),
    (["--render", "/nonexistent-folder/x.png"], "folder /nonexistent-folder does not exist"),
    (["--render", "picture.txt"], "give a .png, .gif or .mp4 file name"),
    (["--model", "/nonexistent.pt", "--relations", "learned"], "no such checkpoint file"),
    (["--model", str(SHIPPED_MODEL)], "give it with --relations learned or --method csg-tl"),
])
def test_run_argument_mistakes_are_one_line_errors(no_episode, capsys, argv, message):
    assert main(["run", *argv]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_render_onto_a_folder_is_refused(no_episode, tmp_path, capsys):
    (tmp_path / "frames.png").mkdir()
    assert main(["run", "--render", str(tmp_path / "frames.png")]) == 1
    assert "is a folder" in capsys.readouterr().err


def test_learned_relations_default_to_the_shipped_checkpoint(monkeypatch, tmp_path):
    from interpomdp.agents import make_agent
    from interpomdp.knowledge.learned import MODEL_ENV, LearnedRelationModel

    monkeypatch.delenv(MODEL_ENV, raising=False)
    agent = make_agent("inter-pomdp", relations="learned")
    assert isinstance(agent.relation_model, LearnedRelationModel)
    monkeypatch.setenv(MODEL_ENV, str(tmp_path / "missing.pt"))
    with pytest.raises(Exception, match="no such relation-model checkpoint"):
        make_agent("inter-pomdp", relations="learned")
