"""The llm backend's constrained answers and its log-likelihood query modes, against a scripted
loopback server (the real local server: tests/test_local_llm.py)."""

from __future__ import annotations

import json

import numpy as np

import test_llm_faults
from interpomdp.knowledge.llm import (
    PROBABILITY_GRID,
    LLMConfig,
    LLMRelationModel,
    answer_schema,
    place_sentence,
)
from test_llm_faults import model_for

server = test_llm_faults.server  # the fixture: a scripted loopback server, breakers reset

ANSWER = json.dumps({"object_furniture": {"Mug": {"CounterTop": 0.9, "Bed": 0.1}},
                     "object_object": {"Mug": {}},
                     "object_room": {"Mug": {"Kitchen": 0.8}}})


def test_the_schema_names_every_pair_and_only_grid_values():
    schema = answer_schema(["Mug"], {"furniture": ["CounterTop", "Bed"], "landmarks": [],
                                     "rooms": ["Kitchen"]})
    rows = schema["properties"]["object_furniture"]["properties"]["Mug"]
    assert rows["required"] == ["CounterTop", "Bed"] and rows["additionalProperties"] is False
    assert rows["properties"]["Bed"] == {"enum": list(PROBABILITY_GRID)}
    assert schema["required"] == ["object_furniture", "object_object", "object_room"]


def test_a_refused_schema_format_is_remembered_and_the_next_one_asked(server, tmp_path):
    # llama-cpp-python's server answers 500 to a response format it does not know
    server.script = [("status", 500, {}, "body.response_format.type: input should be 'text' or "
                      "'json_object'"), ("ok", ANSWER)]
    model = model_for(server, tmp_path)
    rel = model.relations(["Mug"], ["CounterTop", "Bed"], rooms=["Kitchen"])
    np.testing.assert_allclose(rel.c_of, [[0.9, 0.1]])
    first, second = (r["body"]["response_format"] for r in server.requests)
    assert first["type"] == "json_schema" and first["json_schema"]["strict"] is True
    assert second["type"] == "json_object" and "schema" in second
    assert model.stats.fallbacks == 0 and model.stats.answer_counts()["from_model"] == 3
    model.relations(["Mug"], ["CounterTop", "Bed", "Sofa"], rooms=["Kitchen"])
    assert server.requests[2]["body"]["response_format"]["type"] == "json_object"


def test_a_plain_server_error_is_not_taken_for_a_refused_format(server, tmp_path):
    server.script = [("status", 500)]
    model = model_for(server, tmp_path)
    model.relations(["Mug"], ["CounterTop", "Bed"], rooms=["Kitchen"])
    assert model.stats.fallbacks == 1
    assert {r["body"]["response_format"]["type"] for r in server.requests} == {"json_schema"}


def test_one_prompt_per_target_when_asked(server, tmp_path):
    per_target = {t: json.dumps({"object_furniture": {t: {"Bed": 0.5}}, "object_object": {t: {}},
                                 "object_room": {t: {}}}) for t in ("Mug", "Pillow")}
    server.script = [("ok", per_target["Mug"]), ("ok", per_target["Pillow"])]
    model = model_for(server, tmp_path, targets_per_prompt=1)
    rel = model.relations(["Mug", "Pillow"], ["Bed"], rooms=[])
    assert len(server.requests) == 2 and rel.c_of.tolist() == [[0.5], [0.5]]
    assert "Pillow" not in server.requests[0]["body"]["messages"][-1]["content"].split("Target")[1]


def completion_with_logprobs(text: str, logprobs: list[float]) -> str:
    """An echoed /completions answer: ``text`` split in words, each with its logprob."""
    offsets, tokens, at = [], [], 0
    for word in text.split(" "):
        offsets.append(at)
        tokens.append(word if at == 0 else " " + word)
        at += len(tokens[-1])
    return json.dumps({"choices": [{"text": text, "logprobs": {
        "tokens": tokens, "text_offset": offsets, "token_logprobs": [None, *logprobs[1:]]}}]})


def test_loglik_mode_scores_the_place_words_of_each_sentence(server, tmp_path):
    subject, preposition, words = place_sentence("Mug", "DiningTable", "furniture")
    assert f"{subject} {preposition} {words}." == \
        "In a house, a mug is usually found on the dining table."
    assert place_sentence("Egg", "Fridge", "furniture")[1] == "in the"
    n = len("In a house, a mug is usually found".split(" "))
    table = completion_with_logprobs("In a house, a mug is usually found on the dining table.",
                                     [0.0] * n + [-1.0, -1.0, -2.0, -1.0])
    bed = completion_with_logprobs("In a house, a mug is usually found on the bed.",
                                   [-9.0] * n + [-1.0, -1.0, -6.0])
    server.script = [("raw", table), ("raw", bed)]
    model = model_for(server, tmp_path, mode="loglik")
    rel = model.relations(["Mug"], ["DiningTable", "Bed"], rooms=[])
    # the place words only: -5 for the dining table, -8 for the bed (the subject is not counted)
    np.testing.assert_allclose(rel.c_of, [[1.0, np.exp(-3.0)]])
    body = server.requests[0]["body"]
    assert server.requests[0]["path"] == "/v1/completions" and body["echo"] is True
    again = model_for(server, tmp_path, mode="loglik")
    np.testing.assert_allclose(again.relations(["Mug"], ["DiningTable", "Bed"], rooms=[]).c_of,
                               rel.c_of)
    assert again.stats.requests == 0 and again.stats.cache_hits == 2


def test_next_word_mode_reads_the_first_word_among_the_top_tokens(server, tmp_path):
    top = {" table": -0.5, " dining": -1.0, " din": -0.7, " floor": -3.0}
    server.script = [("raw", json.dumps({"choices": [{"text": " table", "logprobs": {
        "tokens": [" table"], "token_logprobs": [-0.5], "top_logprobs": [top]}}]}))]
    model = model_for(server, tmp_path, mode="next-word")
    rel = model.relations(["Mug"], ["DiningTable", "Floor", "Bed"], rooms=[])
    # one prompt ("... found on the") serves every place; "dining" -> the longer " dining"
    assert len(server.requests) == 1
    assert server.requests[0]["body"]["prompt"] == "In a house, a mug is usually found on the"
    np.testing.assert_allclose(rel.c_of, [[1.0, np.exp(-2.0), np.exp(-2.0 - np.log(2))]])


def test_a_dead_endpoint_counts_every_pair_as_a_fallback(tmp_path):
    model = LLMRelationModel(LLMConfig(base_url="http://127.0.0.1:9/v1", model="m", timeout_s=0.5,
                                       max_retries=0, cache_path=None, mode="loglik"))
    rel = model.relations(["Mug"], ["CounterTop", "Bed"], rooms=["Kitchen"])
    assert rel.c_of[0, 0] > rel.c_of[0, 1]  # commonsense answered
    assert model.stats.answer_counts() == {"from_model": 0, "from_fallback": 3,
                                           "share_from_model": 0.0}


def test_serve_without_the_extra_says_in_one_line_what_to_install(monkeypatch, capsys):
    from interpomdp.cli import main
    from interpomdp.knowledge import local_server

    monkeypatch.setattr(local_server, "server_available", lambda: False)
    assert main(["relations", "serve"]) == 1
    err = capsys.readouterr().err
    assert "pip install 'interpomdp[local-llm]'" in err and err.count("\n") == 1
    assert main(["relations", "serve", "--port", "70000"]) == 1
    assert "--port must be 1..65535" in capsys.readouterr().err
