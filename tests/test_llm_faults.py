"""The LLM client against a fault-injecting chat server on loopback: slow, trickling, 5xx, 429 with
``Retry-After``, malformed, oversized and key-echoing replies. Each case checks the deadline, the
fallback, the circuit breaker, what is cached and that the API key is never shown."""

from __future__ import annotations

import json
import logging
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from interpomdp.cli import main
from interpomdp.errors import ConfigError
from interpomdp.knowledge.commonsense import CommonsenseModel
from interpomdp.knowledge.llm import LLMConfig, LLMRelationModel, reset_circuit_breakers
from loopback_chat import ChatServer

# longer than a name quoted in an error (64 characters): a shortened echo must not leak a prefix
KEY = "sk-test-SECRET-" + "0123456789abcdefghijklmnopqrstuvwxyz" * 2
TARGETS, FURNITURE, ROOMS = ("Mug",), ("CounterTop", "Sofa"), ("Kitchen", "LivingRoom")
GOOD = json.dumps({"object_furniture": {"Mug": {"CounterTop": 0.9, "Sofa": 0.1}},
                   "object_room": {"Mug": {"Kitchen": 0.8, "LivingRoom": 0.3}}})


@pytest.fixture
def server():
    reset_circuit_breakers()
    with ChatServer() as s:
        yield s
    reset_circuit_breakers()


def model_for(server, tmp_path, **config) -> LLMRelationModel:
    settings = dict(base_url=server.url, model="faulty", api_key=KEY, timeout_s=1.0,
                    max_retries=0, backoff_s=0.01, cache_path=tmp_path / "cache.sqlite")
    settings.update(config)
    return LLMRelationModel(LLMConfig(**settings))


def ask(model):
    return model.relations(TARGETS, FURNITURE, (), ROOMS)


def commonsense():
    return CommonsenseModel(strict=False).relations(TARGETS, FURNITURE, (), ROOMS)


def cached_answers(tmp_path) -> list[str]:
    path = tmp_path / "cache.sqlite"
    if not path.exists():
        return []
    with sqlite3.connect(path) as db:
        return [row[0] for row in db.execute("SELECT answer FROM answers")]


def test_llm_trickling_reply_ends_at_the_whole_request_deadline(server, tmp_path, caplog):
    # headers at once, then one byte every 0.3 s: a per-read timeout would wait for minutes
    server.script = [("trickle", 0.3, GOOD)]
    model = model_for(server, tmp_path, timeout_s=1.0)
    t0 = time.monotonic()
    with caplog.at_level(logging.INFO, logger="interpomdp"):
        rel = ask(model)
    elapsed = time.monotonic() - t0
    assert elapsed < 2 * 1.0, f"the trickle case took {elapsed:.2f} s for a 1 s deadline"
    assert "no answer within 1 s" in caplog.text
    np.testing.assert_array_equal(rel.c_of, commonsense().c_of)  # the fallback answered
    assert model.stats.fallbacks == 1 and cached_answers(tmp_path) == []


def test_llm_slow_headers_time_out_and_a_fast_reply_after_it_is_used(server, tmp_path):
    server.script = [("slow", 3.0, GOOD), ("ok", GOOD)]
    model = model_for(server, tmp_path, timeout_s=0.5, max_retries=1)
    t0 = time.monotonic()
    rel = ask(model)
    assert time.monotonic() - t0 < 2.0
    assert rel.c_of[0, 0] == pytest.approx(0.9) and model.stats.retries == 1
    assert [json.loads(a) for a in cached_answers(tmp_path)] == [json.loads(GOOD) | {
        "object_object": {}}]


def test_llm_retry_after_is_honoured(server, tmp_path):
    server.script = [("status", 429, {"Retry-After": "1"}), ("ok", GOOD)]
    model = model_for(server, tmp_path, max_retries=1, backoff_s=0.01)
    assert ask(model).c_of[0, 0] == pytest.approx(0.9)
    first, second = server.requests
    assert second["time"] - first["time"] >= 0.95  # waited as asked, not the 0.01 s backoff


def test_llm_retry_after_beyond_the_cap_is_not_waited_for(server, tmp_path, caplog):
    server.script = [("status", 503, {"Retry-After": "3600"})]
    model = model_for(server, tmp_path, max_retries=2)
    t0 = time.monotonic()
    with caplog.at_level(logging.WARNING, logger="interpomdp"):
        ask(model)
    assert time.monotonic() - t0 < 1.0 and len(server.requests) == 1
    assert "asks to retry after 3600 s" in caplog.text and model.stats.fallbacks == 1


def test_llm_circuit_breaker_stops_asking_a_failing_endpoint_and_says_so_once(server, tmp_path,
                                                                              caplog):
    server.script = [("status", 500)]
    config = dict(max_retries=1, breaker_failures=3, cache_path=None)
    with caplog.at_level(logging.WARNING, logger="interpomdp"):
        model = model_for(server, tmp_path, **config)
        for _ in range(7):
            ask(model)
        later = model_for(server, tmp_path, **config)  # a new agent of the same process
        ask(later)
    assert len(server.requests) == 3  # 2 for the first query, 1 more opened the breaker
    assert model.stats.fallbacks == 7 and later.stats.requests == 0
    assert caplog.text.count("not asking it again") == 1
    assert caplog.text.count("falling back to commonsense") == 2  # the two queries that asked


def test_llm_success_resets_the_breaker_count(server, tmp_path):
    server.script = [("status", 500), ("status", 500), ("ok", GOOD), ("status", 500),
                     ("status", 500), ("ok", GOOD)]
    model = model_for(server, tmp_path, breaker_failures=3, max_retries=2, cache_path=None)
    ask(model)
    ask(model)
    assert len(server.requests) == 6 and model.stats.fallbacks == 0


@pytest.mark.parametrize("step, reason", [
    (("raw", "{" * 50 + "not json"), "not a chat completion"),
    (("raw", "[" * 100_000 + "]" * 100_000), "not a chat completion"),
    (("ok", "[" * 100_000 + "]" * 100_000), "nested too deeply"),
    (("ok", json.dumps({"object_room": {"Mug": {"Kitchen": 1e400}}})), "not in [0, 1]"),
])
def test_llm_malformed_replies_fall_back(server, tmp_path, caplog, step, reason):
    server.script = [step]
    model = model_for(server, tmp_path)
    with caplog.at_level(logging.INFO, logger="interpomdp"):
        rel = ask(model)
    assert reason in caplog.text and model.stats.fallbacks == 1
    np.testing.assert_array_equal(rel.c_room, commonsense().c_room)
    assert cached_answers(tmp_path) == []


@pytest.mark.parametrize("declared", [True, False])
def test_llm_oversized_reply_is_refused_at_the_cap(server, tmp_path, caplog, declared):
    server.script = [("huge", 20_000_000, declared)]
    model = model_for(server, tmp_path, max_reply_bytes=100_000, timeout_s=5.0)
    t0 = time.monotonic()
    with caplog.at_level(logging.INFO, logger="interpomdp"):
        ask(model)
    assert time.monotonic() - t0 < 3.0
    assert "byte cap" in caplog.text and model.stats.fallbacks == 1
    assert cached_answers(tmp_path) == []


ECHOES = [
    json.dumps({"object_furniture": {"{key}": {"Sofa": 0.5}}}),  # an unknown target
    json.dumps({"object_furniture": {"Mug": {"x{key}": 0.5}}}),  # an unknown furniture type
    json.dumps({"object_furniture": {"Mug": {"Sofa": "{key}"}}}),  # a probability
    json.dumps({"{key}": {}}),  # an unknown section
]


@pytest.mark.parametrize("template", ECHOES)
def test_llm_key_echoed_by_the_server_is_never_shown(server, tmp_path, caplog, capsys, template):
    server.script = [("echo", template)]
    with caplog.at_level(logging.DEBUG):
        ask(model_for(server, tmp_path))
    shown = caplog.text + "".join(capsys.readouterr())
    assert "***" in shown and KEY not in shown and KEY[:20] not in shown
    assert cached_answers(tmp_path) == []


def test_llm_cache_holds_the_validated_answer_never_the_raw_reply(server, tmp_path):
    # a duplicate field: JSON keeps the second, valid one, but the raw text carries the key
    template = '{"object_room": {"{key}": {"Kitchen": 1}}, "object_room": {"Mug": {"Kitchen": 0.8}}}'
    server.script = [("echo", template)]
    rel = ask(model_for(server, tmp_path))
    assert rel.c_room[0, 0] == pytest.approx(0.8)
    (answer,) = cached_answers(tmp_path)
    assert json.loads(answer)["object_room"] == {"Mug": {"Kitchen": 0.8}}
    assert KEY.encode() not in (tmp_path / "cache.sqlite").read_bytes()


def test_llm_key_never_in_the_cli_output_or_logs(server, tmp_path):
    """The whole command in a process of its own: its stdout, stderr (with debug logs) and cache."""
    server.script = [("echo", ECHOES[0]), ("status", 500), ("echo", ECHOES[2])]
    env = {**os.environ, "INTERPOMDP_LLM_BASE_URL": server.url, "INTERPOMDP_LLM_API_KEY": KEY,
           "INTERPOMDP_LLM_CACHE": str(tmp_path / "cache.sqlite"), "INTERPOMDP_LLM_TIMEOUT": "2",
           "INTERPOMDP_LLM_RETRIES": "2", "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run([sys.executable, "-m", "interpomdp.cli", "-vv", "relations", "query",
                           "Mug", "--backend", "llm", "--furniture", "Sofa", "CounterTop"],
                          env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert len(server.requests) >= 3 and "falling back to commonsense" in done.stderr
    assert KEY not in done.stdout + done.stderr and KEY[:20] not in done.stdout + done.stderr
    assert cached_answers(tmp_path) == []


def test_llm_without_endpoint_or_key_fails_fast_in_one_line(monkeypatch, capsys):
    for name in ("INTERPOMDP_LLM_BASE_URL", "INTERPOMDP_LLM_API_KEY", "OPENAI_API_KEY"):
        monkeypatch.delenv(name, raising=False)
    with pytest.raises(ConfigError, match="no endpoint"):
        LLMRelationModel()
    t0 = time.monotonic()
    assert main(["run", "--relations", "llm"]) == 1
    assert time.monotonic() - t0 < 5.0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "INTERPOMDP_LLM_API_KEY" in err


def test_llm_unusable_cache_is_warned_about_once_and_skipped(server, tmp_path, caplog):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    server.script = [("ok", GOOD)]
    with caplog.at_level(logging.WARNING, logger="interpomdp"):
        first = model_for(server, tmp_path, cache_path=blocker / "cache.sqlite")
        assert ask(first).c_of[0, 0] == pytest.approx(0.9)
        second = model_for(server, tmp_path, cache_path=blocker / "cache.sqlite")
        ask(second)
    assert first.cache is None and len(server.requests) == 2
    assert caplog.text.count("going on without a cache") == 1


def test_llm_cache_that_cannot_be_written_is_warned_about_once(server, tmp_path, caplog,
                                                               monkeypatch):
    server.script = [("ok", GOOD)]
    model = model_for(server, tmp_path)

    def full_disk(*args, **kwargs):
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(model.cache, "_connect", full_disk)
    with caplog.at_level(logging.WARNING, logger="interpomdp"):
        ask(model)
        ask(model)
    assert caplog.text.count("going on without a cache") == 1 and model.stats.fallbacks == 0
    assert len(server.requests) == 2


def test_llm_cached_answers_need_no_endpoint(server, tmp_path):
    server.script = [("ok", GOOD)]
    ask(model_for(server, tmp_path))
    server.script = [("status", 500)]
    again = model_for(server, tmp_path)
    assert ask(again).c_of[0, 0] == pytest.approx(0.9) and again.stats.requests == 0
    assert Path(tmp_path / "cache.sqlite").exists()


def test_llm_gzip_bomb_is_refused_at_the_decoded_cap_with_bounded_memory(server, tmp_path, caplog):
    import tracemalloc

    from loopback_chat import gzip_bomb

    bomb = gzip_bomb(200 << 20)  # 200 MB inflated from about 200 kB
    assert len(bomb) < 400_000
    server.script = [("encoded", "gzip", bomb)]
    model = model_for(server, tmp_path, max_reply_bytes=1_000_000, timeout_s=10.0)
    tracemalloc.start()
    try:
        with caplog.at_level(logging.INFO, logger="interpomdp"):
            rel = ask(model)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 12_000_000, f"{peak / 1e6:.0f} MB held for a 1 MB cap"
    assert "byte cap (decoded)" in caplog.text and model.stats.fallbacks == 1
    np.testing.assert_array_equal(rel.c_of, commonsense().c_of)


@pytest.mark.parametrize("encoding", ["gzip", "deflate"])
def test_llm_compressed_reply_is_decoded(server, tmp_path, encoding):
    import zlib

    from loopback_chat import completion

    pack = zlib.compressobj(6, zlib.DEFLATED, zlib.MAX_WBITS | (16 if encoding == "gzip" else 0))
    server.script = [("encoded", encoding, pack.compress(completion(GOOD)) + pack.flush())]
    model = model_for(server, tmp_path)
    assert ask(model).c_of[0, 0] == pytest.approx(0.9) and model.stats.fallbacks == 0
    assert server.requests[0]["headers"]["Accept-Encoding"] == "gzip, deflate"


def test_llm_reply_in_an_encoding_not_asked_for_falls_back(server, tmp_path, caplog):
    server.script = [("encoded", "br", b"\x0b\x02\x80{}\x03")]
    with caplog.at_level(logging.INFO, logger="interpomdp"):
        ask(model := model_for(server, tmp_path))
    assert "encoding not asked for" in caplog.text and model.stats.fallbacks == 1


def _cli(server, tmp_path, key: str, *command: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "INTERPOMDP_LLM_BASE_URL": server.url, "INTERPOMDP_LLM_API_KEY": key,
           "INTERPOMDP_LLM_CACHE": str(tmp_path / "cache.sqlite"), "INTERPOMDP_LLM_TIMEOUT": "2",
           "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.run([sys.executable, "-m", "interpomdp.cli", *command], env=env,
                          capture_output=True, text=True, timeout=60)


QUERY = ("relations", "query", "Mug", "--backend", "llm", "--furniture", "Sofa", "CounterTop")


@pytest.mark.parametrize("ending", ["\r", "\n", "\r\n", " \t"])
def test_llm_key_from_a_crlf_env_file_is_trimmed_and_never_printed(server, tmp_path, ending):
    assert LLMConfig.from_env({"INTERPOMDP_LLM_API_KEY": KEY + ending}).api_key == KEY
    if ending != "\r":
        return  # the whole command once, as a CRLF .env file leaves the key
    server.script = [("ok", GOOD)]
    done = _cli(server, tmp_path, KEY + ending, *QUERY)
    assert done.returncode == 0, done.stderr
    assert server.requests[0]["headers"]["Authorization"] == f"Bearer {KEY}"
    assert KEY[:20] not in done.stdout + done.stderr and "falling back" not in done.stderr


@pytest.mark.parametrize("inside", ["\r", "\n", "\x07", "\x1b", " "])
def test_llm_key_with_a_control_character_is_refused_in_one_line_unshown(server, tmp_path, inside):
    key = KEY[:30] + inside + KEY[30:]
    with pytest.raises(ConfigError, match="position 31") as refused:
        LLMConfig(api_key=key)
    assert KEY[:20] not in str(refused.value) and KEY[30:] not in str(refused.value)
    if inside != "\r":
        return  # the whole command once
    done = _cli(server, tmp_path, key, *QUERY)
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    assert "API key" in done.stderr and "position 31" in done.stderr
    assert KEY[:20] not in done.stdout + done.stderr and KEY[30:] not in done.stderr
    assert not server.requests


def test_llm_non_ascii_key_falls_back_to_commonsense_in_one_line(server, tmp_path, caplog):
    key = KEY + "\u00e9"
    done = _cli(server, tmp_path, key, *QUERY)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert done.stderr.count("\n") == 1 and "non-ASCII" in done.stderr and "commonsense" in done.stderr
    assert KEY[:20] not in done.stdout + done.stderr and not server.requests
    with caplog.at_level(logging.INFO, logger="interpomdp"):
        model = model_for(server, tmp_path, api_key=key)
        rel = ask(model)
        ask(model)
    np.testing.assert_array_equal(rel.c_of, commonsense().c_of)
    assert caplog.text.count("non-ASCII") == 1 and model.stats.fallbacks == 2


def test_llm_key_redaction_covers_its_escaped_forms():
    from interpomdp.knowledge.llm import redact_key

    key = KEY + "\u00e9\u2603"
    for shown in (key, repr(key), repr(f"Bearer {key}".encode()), json.dumps(key), ascii(key),
                  json.dumps(key, ensure_ascii=False)):
        text = redact_key(f"Illegal header value {shown}", [key])
        assert KEY[:20] not in text and "***" in text, text
