"""What a user reads: suggestions for mistyped names, help texts with their defaults."""

from __future__ import annotations

import pytest

from interpomdp.cli import build_parser, main
from interpomdp.errors import did_you_mean


@pytest.mark.parametrize(("argv", "hint"), [
    (["run", "--method", "inter-pomd"], "did you mean 'inter-pomdp'?"),
    (["run", "--method", "Oracle"], "did you mean 'oracle'?"),
    (["run", "--targets", "Eggs"], "did you mean 'Egg'?"),
    (["run", "--relations", "commonsens"], "did you mean 'commonsense'?"),
    (["relations", "eval", "--backend", "lerned"], "did you mean 'learned'?"),
    (["bench", "--methods", "oracel", "--generate", "1", "--trials", "1"], "did you mean 'oracle'?"),
])
def test_a_mistyped_name_gets_a_suggestion(argv, hint, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("interpomdp: error:") and hint in err and "Traceback" not in err


def test_no_suggestion_for_a_name_like_nothing():
    assert did_you_mean("zebra", ["inter-pomdp", "oracle"]) == ""


def _parsers(parser):
    yield parser
    for action in parser._actions:
        for child in getattr(action, "choices", None) or {}:
            if hasattr(action.choices[child], "format_help"):
                yield from _parsers(action.choices[child])


def test_help_texts_show_defaults_and_no_markup():
    for parser in _parsers(build_parser()):
        text = parser.format_help()
        assert "``" not in text and "`" not in text, parser.prog
    run_help = next(p for p in _parsers(build_parser()) if p.prog.endswith(" run")).format_help()
    assert "(default: inter-pomdp)" in run_help and "(default: 0)" in run_help
