"""Relations from a large language model behind any OpenAI-compatible endpoint.

Three query modes (``LLMConfig.mode``):

- ``chat`` (the paper's): the structured prompt (the known furniture, the landmarks found, the
  targets, each object with its location / category / usage attributes) goes to
  ``/chat/completions`` of GPT-4o, or of a local vLLM, Ollama or llama.cpp server. The answer is
  constrained to the JSON schema of the asked names where the server supports it (OpenAI's
  ``json_schema`` response format, else llama.cpp's ``json_object`` with a ``schema``, else plain
  JSON mode, else no response format: each refused form is remembered per endpoint), then
  validated (known names only, probabilities in [0, 1]).
- ``loglik``: each candidate place is scored by the model's log-likelihood of a short sentence
  ("In a house, a mug is usually found on the dining table."), read from ``/completions`` with
  ``echo`` and ``logprobs``; a target's affinities are the places' likelihoods over the best one's.
  A small model that writes poor JSON can still rank this way.
- ``next-word``: the same from one request per target and preposition: the log-probability of the
  token that starts each place's first word, among the most likely next tokens after "In a house, a
  mug is usually found on the" (for servers that score echoed prompts slowly).

Answers are cached on disk in SQLite, keyed by model and request, so reruns are free and
reproducible.

Every request has a whole-request deadline (``timeout_s``: connecting, waiting and reading the reply
together, however slowly the server trickles it) and a reply-size cap on the decoded reply (a
gzip or deflate reply is inflated a bounded chunk at a time). Timeouts and server errors
are retried a bounded number of times with exponential backoff, or after the server's
``Retry-After``; when the endpoint still fails, the query is answered by the fallback model
(commonsense) and a warning says why. After ``breaker_failures`` failed requests in a row the
endpoint is not asked again in this process (a circuit breaker, announced once). The API key
travels only in the ``Authorization`` header: it never enters logs, the cache or error messages,
even when a server echoes it back, in any escaped form. Whitespace around the key (a CRLF ``.env``
file) is dropped; a key with a control character inside is refused; a non-ASCII key, which no HTTP
header carries, is warned about once and the fallback answers. An unusable cache is warned about
once and the run goes on without it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import sqlite3
import threading
import time
import zlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from email.utils import parsedate_to_datetime
from pathlib import Path

import httpx
import numpy as np

from interpomdp.errors import ConfigError, InterPOMDPError
from interpomdp.knowledge.commonsense import CommonsenseModel
from interpomdp.knowledge.household import ObjectAttributes
from interpomdp.knowledge.relations import RelationModel, Relations
from interpomdp.knowledge.text_encoder import phrase

log = logging.getLogger(__name__)

DEFAULT_BASE_URL = "https://api.openai.com/v1"
DEFAULT_CACHE = Path.home() / ".cache" / "interpomdp" / "llm-relations.sqlite"
SECTIONS = {"object_furniture": "furniture", "object_object": "landmarks", "object_room": "rooms"}
_NAME_CHARS = re.compile(r"[^A-Za-z0-9 _-]+")
_TEXT_CHARS = re.compile(r"[^A-Za-z0-9 ,.;:'()/_-]+")
MAX_NAME = 64
MAX_TEXT = 160
MODES = ("chat", "loglik", "next-word")
NEXT_WORD_TOP = 20  # next-word mode: how many most likely next tokens to ask for (vLLM's cap is 20)
PROBABILITY_GRID = tuple(k / 10 for k in range(11))  # the values a constrained answer may use
# response formats, most constrained first; a server that refuses one is asked the next
FORMATS = ("json_schema", "json_object_schema", "json_object", "none")


class _KeyRedactor(logging.Filter):
    """Blanks the API keys in use out of the HTTP libraries' own log records (their debug traces
    print response headers, which a hostile server may fill with the key)."""

    LOGGERS = ("httpx", "httpcore.connection", "httpcore.http11", "httpcore.http2",
               "httpcore.proxy")

    def __init__(self) -> None:
        super().__init__()
        self.keys: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        redacted = redact_key(message, self.keys)
        if redacted != message:
            record.msg, record.args = redacted, ()
        return True

    def watch(self, key: str) -> None:
        if not self.keys:
            for name in self.LOGGERS:
                logging.getLogger(name).addFilter(self)
        self.keys.add(key)


def _key_forms(key: str) -> list[str]:
    """``key`` as text, as Python's repr, ascii and JSON escape it, and as bytes' repr shows its
    UTF-8."""
    forms = {key, repr(key)[1:-1], ascii(key)[1:-1], json.dumps(key)[1:-1],
             json.dumps(key, ensure_ascii=False)[1:-1], repr(key.encode("utf-8", "surrogatepass"))[2:-1]}
    return sorted((f for f in forms if f), key=len, reverse=True)


def redact_key(text: str, keys) -> str:
    """``text`` with every form of each of ``keys`` blanked out as ``***``."""
    for key in keys:
        for form in _key_forms(key):
            text = text.replace(form, "***")
    return text


def _checked_key(key: str | None) -> str | None:
    """The key without the whitespace around it (a CRLF ``.env`` file leaves a CR); a key with a
    control character inside is refused, without showing it."""
    if key is None:
        return None
    key = key.strip()
    bad = next((i for i, ch in enumerate(key) if ch.isspace() or not ch.isprintable()), None)
    if bad is not None:
        raise ConfigError(f"the LLM API key (INTERPOMDP_LLM_API_KEY or OPENAI_API_KEY) holds a space or "
                          f"control character at position {bad + 1}; it is not shown")
    return key or None


_REDACTOR = _KeyRedactor()


class LLMError(InterPOMDPError):
    """The endpoint could not give a valid answer (raised only when there is no fallback)."""


@dataclass(frozen=True)
class LLMConfig:
    """Where and how to ask. ``api_key`` is kept out of ``repr``; ``cache_path=None`` disables the
    cache.

    ``base_url`` includes the API version prefix, as OpenAI clients expect (``.../v1``).
    """

    base_url: str = DEFAULT_BASE_URL
    model: str = "gpt-4o"
    api_key: str | None = field(default=None, repr=False)
    timeout_s: float = 30.0  # whole-request deadline: connect, wait and read the reply
    max_retries: int = 2
    backoff_s: float = 1.0
    max_reply_bytes: int = 1_000_000  # a longer reply is refused (a relation answer is a few kB)
    max_retry_after_s: float = 60.0  # a server asking to wait longer is not retried
    breaker_failures: int = 5  # failed requests in a row after which the endpoint is not asked
    temperature: float = 0.0
    json_mode: bool = True  # ask for response_format json_object (OpenAI, vLLM, Ollama, llama.cpp)
    constrained: bool = True  # ask for the answer's JSON schema where the server supports it
    mode: str = "chat"  # "chat": the paper's prompt; "loglik": sentence log-likelihoods (MODES)
    targets_per_prompt: int = 0  # chat: targets asked per request (0: all in one, as the paper)
    cache_path: Path | None = DEFAULT_CACHE

    def __post_init__(self) -> None:
        object.__setattr__(self, "api_key", _checked_key(self.api_key))
        if not re.match(r"^https?://[^\s/]+", self.base_url):
            raise ConfigError(f"LLM base URL must start with http:// or https://, got "
                              f"{_without_query(self.base_url)!r}")
        if not self.model:
            raise ConfigError("LLM model name is empty")
        if self.mode not in MODES:
            raise ConfigError(f"LLM mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.targets_per_prompt < 0:
            raise ConfigError(f"LLM targets_per_prompt must be >= 0, got {self.targets_per_prompt}")
        if not self.timeout_s > 0 or self.max_retries < 0 or self.backoff_s < 0:
            raise ConfigError(f"LLM timeout must be > 0 and retries / backoff >= 0 (timeout_s="
                              f"{self.timeout_s}, max_retries={self.max_retries}, "
                              f"backoff_s={self.backoff_s})")
        if self.max_reply_bytes < 1 or self.breaker_failures < 1 or self.max_retry_after_s < 0:
            raise ConfigError(f"LLM reply cap and breaker must be >= 1, Retry-After cap >= 0 "
                              f"(max_reply_bytes={self.max_reply_bytes}, breaker_failures="
                              f"{self.breaker_failures}, max_retry_after_s={self.max_retry_after_s})")

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None, **overrides) -> LLMConfig:
        """Read ``INTERPOMDP_LLM_BASE_URL``, ``INTERPOMDP_LLM_MODEL``, ``INTERPOMDP_LLM_API_KEY``
        (or ``OPENAI_API_KEY``), ``INTERPOMDP_LLM_TIMEOUT``, ``INTERPOMDP_LLM_RETRIES``,
        ``INTERPOMDP_LLM_BREAKER``, ``INTERPOMDP_LLM_MODE``, ``INTERPOMDP_LLM_TARGETS_PER_PROMPT``
        and ``INTERPOMDP_LLM_CACHE`` (a path; empty disables the cache); ``overrides`` win."""
        env = os.environ if env is None else env
        values: dict = {}
        if env.get("INTERPOMDP_LLM_BASE_URL"):
            values["base_url"] = env["INTERPOMDP_LLM_BASE_URL"].rstrip("/")
        if env.get("INTERPOMDP_LLM_MODEL"):
            values["model"] = env["INTERPOMDP_LLM_MODEL"]
        if env.get("INTERPOMDP_LLM_MODE"):
            values["mode"] = env["INTERPOMDP_LLM_MODE"]
        key = env.get("INTERPOMDP_LLM_API_KEY") or env.get("OPENAI_API_KEY")
        if key:
            values["api_key"] = key
        for name, attr, kind in (("INTERPOMDP_LLM_TIMEOUT", "timeout_s", float),
                                 ("INTERPOMDP_LLM_RETRIES", "max_retries", int),
                                 ("INTERPOMDP_LLM_BREAKER", "breaker_failures", int),
                                 ("INTERPOMDP_LLM_TARGETS_PER_PROMPT", "targets_per_prompt", int)):
            if env.get(name):
                try:
                    values[attr] = kind(env[name])
                except ValueError:
                    raise ConfigError(f"{name}: expected a number, got {env[name]!r}") from None
        if "INTERPOMDP_LLM_CACHE" in env:
            cache = env["INTERPOMDP_LLM_CACHE"]
            values["cache_path"] = Path(cache) if cache else None
        values.update(overrides)
        return cls(**values)


@dataclass
class LLMStats:
    """Counters of one model's traffic (requests sent, cache hits, retries, fallbacks) and of the
    relation values (target, place pairs) it gave: ``from_model`` came from the endpoint's
    answers (fresh or cached), ``from_fallback`` from the fallback model."""

    requests: int = 0
    cache_hits: int = 0
    retries: int = 0
    fallbacks: int = 0  # queries (chat prompts, loglik rows) answered by the fallback model
    filled: int = 0  # pairs the answer left out, taken from the fallback model
    from_model: int = 0
    from_fallback: int = 0

    def answer_counts(self) -> dict:
        """``from_model``, ``from_fallback`` and the share from the model (``None`` before any)."""
        total = self.from_model + self.from_fallback
        return {"from_model": self.from_model, "from_fallback": self.from_fallback,
                "share_from_model": round(self.from_model / total, 4) if total else None}


def sanitize_name(name: str) -> str:
    """A type name safe for a prompt: letters, digits, space, ``_`` and ``-``; at most 64 chars."""
    clean = " ".join(_NAME_CHARS.sub(" ", str(name)).split())[:MAX_NAME].strip()
    if not clean:
        raise ConfigError(f"object type name {name!r} has no usable characters for an LLM prompt")
    return clean


def _sanitize_text(text: str) -> str:
    return " ".join(_TEXT_CHARS.sub(" ", text).split())[:MAX_TEXT]


def _without_query(url: str) -> str:
    return url.split("?", 1)[0]


_warned_caches: set[str] = set()


def _warn_cache_once(path: Path, problem: str) -> None:
    if str(path) not in _warned_caches:
        _warned_caches.add(str(path))
        log.warning("LLM cache %s %s; going on without a cache", path, problem)


class RelationCache:
    """SQLite store of validated answers, keyed by a hash of the model and the prompt.

    A cache that cannot be opened or written is warned about once (per path and process); the run
    goes on without it (:meth:`open` returns ``None``, a failed write disables the cache)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.writable = True
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._connect() as db:
            db.execute("CREATE TABLE IF NOT EXISTS answers (key TEXT PRIMARY KEY, model TEXT, "
                       "answer TEXT NOT NULL, created REAL)")

    @classmethod
    def open(cls, path: str | Path) -> RelationCache | None:
        try:
            return cls(path)
        except (OSError, sqlite3.Error) as exc:
            _warn_cache_once(Path(path), f"cannot be opened ({exc})")
            return None

    def _connect(self) -> sqlite3.Connection:
        return sqlite3.connect(self.path, timeout=10.0)

    def get(self, key: str) -> str | None:
        try:
            with self._connect() as db:
                row = db.execute("SELECT answer FROM answers WHERE key = ?", (key,)).fetchone()
        except (OSError, sqlite3.Error) as exc:
            _warn_cache_once(self.path, f"cannot be read ({exc})")
            return None
        return row[0] if row else None

    def put(self, key: str, model: str, answer: str) -> None:
        if not self.writable:
            return
        try:
            with self._connect() as db:
                db.execute("INSERT OR REPLACE INTO answers VALUES (?, ?, ?, ?)",
                           (key, model, answer, time.time()))
        except (OSError, sqlite3.Error) as exc:
            self.writable = False
            _warn_cache_once(self.path, f"cannot be written ({exc})")


def build_messages(
    targets: Sequence[tuple[str, ObjectAttributes]],
    furniture: Sequence[str],
    landmarks: Sequence[tuple[str, ObjectAttributes]],
    rooms: Sequence[str],
) -> list[dict[str, str]]:
    """The paper's structured prompt; every name and attribute must already be sanitised."""

    def describe(name: str, a: ObjectAttributes) -> str:
        return (f"- {name}: category: {_sanitize_text(a.category)}; location: "
                f"{_sanitize_text(a.location)}; usage: {_sanitize_text(a.usage)}")

    explored = "\n".join(describe(n, a) for n, a in landmarks) or "- none yet"
    user = "\n".join([
        "A mobile robot searches a house for target objects. It knows the rooms and furniture, and "
        "has found some objects (landmarks) so far.",
        f"Room types: {', '.join(rooms) or 'none'}",
        f"Known furniture types: {', '.join(furniture) or 'none'}",
        "Objects found so far:",
        explored,
        "Target objects:",
        "\n".join(describe(n, a) for n, a in targets),
        "",
        "For every target object, estimate:",
        '- "object_furniture": for each known furniture type, the probability (0 to 1) that the '
        "target rests on or in a piece of furniture of that type;",
        '- "object_object": for each object found so far, the probability (0 to 1) that the target '
        "is within about 1 metre of it;",
        '- "object_room": for each room type, the probability (0 to 1) that the target is in a '
        "room of that type.",
        "Use exactly the names listed above. Answer with one JSON object and nothing else:",
        '{"object_furniture": {"<target>": {"<furniture>": p}}, '
        '"object_object": {"<target>": {"<object>": p}}, '
        '"object_room": {"<target>": {"<room>": p}}}',
    ])
    system = ("You are a household commonsense reasoner helping a robot find objects. You know "
              "where things are usually kept in homes. You answer only with valid JSON.")
    return [{"role": "system", "content": system}, {"role": "user", "content": user}]


def answer_schema(targets: Sequence[str], columns: Mapping[str, Sequence[str]]) -> dict:
    """The JSON schema of a complete answer for these names: every section, every target, every
    column, each value one of :data:`PROBABILITY_GRID` (an enum, which llama.cpp's grammars and
    OpenAI's strict schemas both enforce, where a number range is not)."""

    def closed(properties: dict) -> dict:
        return {"type": "object", "properties": properties, "required": list(properties),
                "additionalProperties": False}

    value = {"enum": list(PROBABILITY_GRID)}
    return closed({section: closed({t: closed({c: value for c in columns[kind]}) for t in targets})
                   for section, kind in SECTIONS.items()})


PREFIX = "In a house, "


def _article(words: str) -> str:
    return f"an {words}" if words[:1] in "aeiou" else f"a {words}"


def place_sentence(target: str, place: str, kind: str) -> tuple[str, str, str]:
    """The sentence saying ``target`` is usually at ``place`` (a furniture type, ``"Floor"``, a
    room type or, ``kind="landmarks"``, an object type), in three parts: ("In a house, a mug is
    usually found", "on the", "dining table"); whole, with a full stop, it is the loglik mode's
    sentence, and the first two parts are the next-word mode's prompt."""
    subject = f"{PREFIX}{_article(phrase(target))} is usually found"
    if kind == "landmarks":
        preposition = "near the"
    else:
        preposition = "in the" if kind == "rooms" or place in CONTAINERS else "on the"
    return subject, preposition, phrase(place)


# furniture a thing is *in* rather than *on*, for the loglik sentences
CONTAINERS = frozenset({"Fridge", "Drawer", "Cabinet", "GarbageCan", "Microwave", "Safe", "Box",
                        "Sink", "SinkBasin", "Bathtub", "BathtubBasin", "LaundryHamper", "Dresser",
                        "Toaster", "CoffeeMachine", "Pot", "Pan", "Bowl", "Cup", "Mug"})


class InvalidAnswer(ValueError):
    """The endpoint answered, but not with a usable relation JSON."""


def parse_answer(
    content: str, targets: Sequence[str], columns: Mapping[str, Sequence[str]],
    redact: Callable[[str], str] = str,
) -> dict[str, dict[str, dict[str, float]]]:
    """Validate a model's answer: one JSON object (a Markdown code fence is tolerated), sections of
    ``SECTIONS``, known targets and column names only, probabilities finite and in [0, 1].

    Names match exactly or up to case, spaces, ``_`` and ``-`` ("counter top" is "CounterTop");
    the result uses the names as asked. An unknown name quoted in an error goes through ``redact``
    first (whole, before it is shortened)."""

    def shown(name: str) -> str:
        return repr(redact(str(name))[:MAX_NAME])

    text = content.strip()
    fence = re.match(r"^```(?:json)?\s*(.*?)\s*```$", text, re.DOTALL)
    if fence:
        text = fence.group(1)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidAnswer(f"answer is not JSON ({exc.msg} at char {exc.pos})") from None
    except RecursionError:
        raise InvalidAnswer("answer is JSON nested too deeply") from None
    if not isinstance(data, dict):
        raise InvalidAnswer(f"answer is a JSON {type(data).__name__}, expected an object")
    unknown_sections = set(data) - set(SECTIONS)
    if unknown_sections:
        raise InvalidAnswer(f"unknown answer fields {', '.join(map(shown, sorted(unknown_sections)))}")
    target_of = _name_matcher(targets)
    out: dict[str, dict[str, dict[str, float]]] = {}
    for section, column_kind in SECTIONS.items():
        block = data.get(section, {})
        if not isinstance(block, dict):
            raise InvalidAnswer(f"{section} must be an object")
        column_of = _name_matcher(columns[column_kind])
        out[section] = {}
        for answered_target, row in block.items():
            target = target_of(answered_target)
            if target is None:
                raise InvalidAnswer(f"{section}: unknown target {shown(answered_target)}")
            if not isinstance(row, dict):
                raise InvalidAnswer(f"{section}.{target} must be an object")
            parsed = out[section].setdefault(target, {})
            for answered_name, p in row.items():
                name = column_of(answered_name)
                if name is None:
                    raise InvalidAnswer(f"{section}.{target}: unknown {column_kind} type "
                                        f"{shown(answered_name)}")
                if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p <= 1.0:
                    raise InvalidAnswer(f"{section}.{target}.{name}: probability {redact(repr(p))[:20]} "
                                        "not in [0, 1]")
                parsed[name] = float(p)
    return out


def _loose(name: str) -> str:
    return re.sub(r"[\s_-]+", "", name).lower()


def _name_matcher(names: Sequence[str]) -> Callable[[str], str | None]:
    """name -> the asked name it denotes (exact, else unique up to case / spaces / ``_`` / ``-``)."""
    exact = set(names)
    loose: dict[str, str | None] = {}
    for n in names:
        key = _loose(n)
        loose[key] = None if key in loose and loose[key] != n else n
    return lambda answered: answered if answered in exact else loose.get(_loose(answered))


class LLMRelationModel(RelationModel):
    """C_of, C_oo and room affinities asked of an LLM, validated, cached, with a logged fallback.

    Args:
        config: endpoint settings (default: :meth:`LLMConfig.from_env`).
        fallback: the model that answers when the endpoint fails and fills pairs the answer omits
            (default: non-strict commonsense). ``None`` raises :class:`LLMError` on failure instead.
        client: an ``httpx.Client`` to reuse (tests, connection pooling); made on demand otherwise.
    """

    name = "llm"

    def __init__(
        self,
        config: LLMConfig | None = None,
        fallback: RelationModel | str | None = "commonsense",
        client: httpx.Client | None = None,
    ):
        self.config = config or LLMConfig.from_env()
        if not self.config.api_key and self.config.base_url == DEFAULT_BASE_URL:
            raise ConfigError("the llm relation backend has no endpoint: set INTERPOMDP_LLM_API_KEY "
                              "(or OPENAI_API_KEY) for the OpenAI API, or INTERPOMDP_LLM_BASE_URL "
                              "for a local server")
        if self.config.api_key:
            _REDACTOR.watch(self.config.api_key)
        self._unusable = None  # why the endpoint cannot be asked at all
        self.fallback = CommonsenseModel(strict=False) if fallback == "commonsense" else fallback
        self._attributes = CommonsenseModel(strict=False)
        self.cache = RelationCache.open(self.config.cache_path) if self.config.cache_path else None
        self._client = client
        self.stats = LLMStats()
        if self.config.api_key and not self.config.api_key.isascii():
            self._unusable = ("the LLM API key (INTERPOMDP_LLM_API_KEY or OPENAI_API_KEY) holds "
                              "non-ASCII characters, which no HTTP header carries")
            if self.fallback is None:
                raise LLMError(self._unusable)
            log.warning("%s: not asking %s; %s answers instead", self._unusable,
                        self._endpoint_for_logs(), self.fallback.name)

    def attributes(self, object_type: str) -> ObjectAttributes:
        return self._attributes.attributes(object_type)

    def _relations(self, t: tuple[str, ...], f: tuple[str, ...], lm: tuple[str, ...],
                   r: tuple[str, ...]) -> Relations:
        names = {kind: _sanitized(values, kind) for kind, values in
                 (("targets", t), ("furniture", f), ("landmarks", lm), ("rooms", r))}
        columns = {kind: [names[kind][x] for x in orig]
                   for kind, orig in (("furniture", f), ("landmarks", lm), ("rooms", r))}
        base = self.fallback.relations(t, f, lm, r) if self.fallback is not None else None
        arrays = {section: np.full((len(t), len(columns[kind])), np.nan)
                  for section, kind in SECTIONS.items()}
        if self.config.mode != "chat":
            self._loglik_rows(t, names["targets"], columns, arrays)
        else:
            step = self.config.targets_per_prompt or max(len(t), 1)
            for k in range(0, len(t), step):
                self._chat_rows(t, k, k + step, names, columns, arrays)
        fallback_arrays = {"object_furniture": "c_of", "object_object": "c_oo",
                           "object_room": "c_room"}
        for section, array in arrays.items():
            missing = np.isnan(array)
            self.stats.from_model += int(array.size - missing.sum())
            if missing.any():
                self.stats.from_fallback += int(missing.sum())
                if base is None:
                    raise LLMError(f"{section}: no answer for {int(missing.sum())} pairs")
                array[missing] = getattr(base, fallback_arrays[section])[missing]
        return Relations(t, f, lm, r, arrays["object_furniture"], arrays["object_object"],
                         arrays["object_room"], tuple(self.attributes(x) for x in t))

    def _chat_rows(self, t, lo, hi, names, columns, arrays) -> None:
        """Ask the paper's prompt for targets ``t[lo:hi]``; write the values it gave into their
        rows of ``arrays`` (a failed prompt leaves them NaN, for the fallback)."""
        chosen = t[lo:hi]
        messages = build_messages(
            [(names["targets"][x], self.attributes(x)) for x in chosen],
            columns["furniture"],
            [(names["landmarks"][x], self.attributes(x)) for x in names["landmarks"]],
            columns["rooms"],
        )
        target_names = [names["targets"][x] for x in chosen]
        schema = answer_schema(target_names, columns) if self.config.constrained else None
        try:
            answer = self._ask(
                self.cache_key(messages),
                lambda: self._chat_content(messages, schema),
                lambda text: parse_answer(text, target_names, columns, redact=self._redact),
                lambda value: json.dumps(value, sort_keys=True))
        except LLMError as exc:
            self._fell_back(exc)
            return
        left_out = 0
        for section, kind in SECTIONS.items():
            array = arrays[section]
            for i, target in enumerate(target_names, start=lo):
                row = answer[section].get(target, {})
                for j, col in enumerate(columns[kind]):
                    p = row.get(col)
                    if p is None:
                        left_out += 1
                    else:
                        array[i, j] = p
        self.stats.filled += left_out

    def _loglik_rows(self, t, target_names, columns, arrays) -> None:
        """Score every (target, place) pair by its sentence (``loglik``) or by its first word after
        the sentence's prompt (``next-word``); affinities are ``exp(score - best score)`` per row.
        A row with any unanswered request stays NaN (for the fallback)."""
        for section, kind in SECTIONS.items():
            array = arrays[section]
            for i, target in enumerate(t):
                scores = []
                for col in columns[kind]:
                    subject, preposition, words = place_sentence(target_names[target], col, kind)
                    try:
                        if self.config.mode == "loglik":
                            scores.append(self._sentence_logprob(
                                f"{subject} {preposition} {words}.", len(subject)))
                        else:
                            scores.append(_word_logprob(
                                self._next_tokens(f"{subject} {preposition}"), words))
                    except LLMError as exc:
                        self._fell_back(exc)
                        break
                else:
                    if scores:
                        array[i] = np.exp(np.asarray(scores) - max(scores))

    def _next_tokens(self, prompt: str) -> dict[str, float]:
        """The most likely next tokens after ``prompt`` with their log-probabilities."""
        key = _digest({"model": self.config.model, "mode": "next-word", "prompt": prompt,
                       "top": NEXT_WORD_TOP})
        return self._ask(key, lambda: json.dumps(self._completion_top(prompt)), _parse_top,
                         lambda value: json.dumps(value, sort_keys=True))

    def _completion_top(self, prompt: str) -> dict[str, float]:
        body = self._post("completions", {"model": self.config.model, "prompt": prompt,
                                          "max_tokens": 1, "logprobs": NEXT_WORD_TOP,
                                          "temperature": 0.0})
        try:
            top = body["choices"][0]["logprobs"]["top_logprobs"][0]
        except (KeyError, IndexError, TypeError):
            raise InvalidAnswer("response has no top logprobs (does the server support logprobs "
                                "on /completions?)") from None
        return _parse_top(json.dumps(top))

    def _fell_back(self, exc: LLMError) -> None:
        if self.fallback is None:
            raise exc
        self.stats.fallbacks += 1
        if isinstance(exc, CircuitOpen):  # announced once, when it opened
            log.debug("LLM endpoint skipped (%s); answered by %s", exc, self.fallback.name)
        else:
            log.warning("LLM relations unavailable (%s); falling back to %s", exc,
                        self.fallback.name)

    def _sentence_logprob(self, sentence: str, start: int) -> float:
        """Sum of the log-probabilities of ``sentence``'s tokens from char ``start`` on."""
        key = _digest({"model": self.config.model, "mode": "loglik", "prompt": sentence,
                       "from": start})
        return self._ask(key, lambda: json.dumps(self._completion_logprob(sentence, start)),
                         _parse_logprob, json.dumps)

    # -- the endpoint ---------------------------------------------------------------------------

    def _payload(self, messages: list[dict[str, str]], schema: dict | None = None,
                 form: str = "json_object") -> dict:
        payload = {"model": self.config.model, "messages": messages,
                   "temperature": self.config.temperature}
        if form == "json_schema":
            payload["response_format"] = {"type": "json_schema", "json_schema": {
                "name": "relations", "strict": True, "schema": schema}}
        elif form == "json_object_schema":
            payload["response_format"] = {"type": "json_object", "schema": schema}
        elif form == "json_object":
            payload["response_format"] = {"type": "json_object"}
        return payload

    def _formats(self, schema: dict | None) -> list[str]:
        """The response formats to try for a chat request, most constrained first."""
        return [f for f in FORMATS if (schema is not None or "schema" not in f)
                and (self.config.json_mode or f != "json_object")]

    def cache_key(self, messages: list[dict[str, str]]) -> str:
        """A hash of the model, the prompt and the sampling settings (never the API key)."""
        return _digest({"model": self.config.model, "messages": messages,
                        "temperature": self.config.temperature, "json_mode": self.config.json_mode,
                        "constrained": self.config.constrained})

    def _ask(self, key: str, fetch: Callable[[], str], parse: Callable[[str], object],
             store: Callable[[object], str]):
        """The cached answer under ``key``, else ``parse(fetch())`` with retries, backoff, the
        circuit breaker, and the validated answer (``store(answer)``) written to the cache."""
        if self.cache is not None:
            cached = self.cache.get(key)
            if cached is not None:
                try:
                    answer = parse(cached)
                    self.stats.cache_hits += 1
                    return answer
                except InvalidAnswer as exc:
                    log.warning("ignoring an invalid cached LLM answer (%s)", exc)
        if self._unusable:
            raise CircuitOpen(self._unusable)  # announced once, when the model was made
        breaker = self._breaker()
        if breaker.open:
            raise CircuitOpen(f"{self.config.model} at {self._endpoint_for_logs()} failed "
                              f"{breaker.failures} requests in a row")
        problem, wait_asked = "no attempt", None
        attempts = self.config.max_retries + 1
        for attempt in range(attempts):
            if attempt:
                wait = self.config.backoff_s * 2 ** (attempt - 1)
                if wait_asked is not None:
                    if wait_asked > self.config.max_retry_after_s:
                        problem += f"; the server asks to retry after {wait_asked:g} s"
                        break
                    wait = max(wait, wait_asked)
                self.stats.retries += 1
                time.sleep(wait)
            try:
                answer = parse(fetch())
            except (_Retryable, InvalidAnswer, LLMError) as exc:
                invalid = "invalid answer: " if isinstance(exc, InvalidAnswer) else ""
                problem = self._redact(f"{invalid}{exc}")
                wait_asked = getattr(exc, "retry_after", None)
                log.info("LLM attempt %d/%d failed: %s", attempt + 1, attempts, problem)
                if self._failed(breaker) or isinstance(exc, LLMError):
                    break
                continue
            breaker.failures = 0
            if self.cache is not None:  # the answer as validated, never the raw reply
                self.cache.put(key, self.config.model, store(answer))
            return answer
        raise LLMError(f"{self.config.model} at {self._endpoint_for_logs()}: {problem} "
                       f"(after {attempt + 1} attempt{'s' if attempt else ''})")

    def _chat_content(self, messages: list[dict[str, str]], schema: dict | None) -> str:
        """The message content of one chat completion, in the most constrained response format
        this endpoint accepts (a format it refuses with HTTP 400 / 422 is not asked again)."""
        forms = self._formats(schema)
        refused = _REFUSED_FORMATS.setdefault((self.config.base_url, self.config.model), set())
        for form in [f for f in forms if f not in refused]:
            try:
                body = self._post("chat/completions", self._payload(messages, schema, form))
            except _Refused as exc:
                if form == "none":
                    raise
                refused.add(form)
                log.info("%s refuses response format %s (%s); asking without it",
                         self._endpoint_for_logs(), form, exc)
                continue
            try:
                content = body["choices"][0]["message"]["content"]
            except (KeyError, IndexError, TypeError):
                raise InvalidAnswer("response is not a chat completion") from None
            if not isinstance(content, str):
                raise InvalidAnswer("message content is not text")
            return content
        raise LLMError("no response format left to ask in")  # unreachable: "none" is never refused

    def _completion_logprob(self, sentence: str, start: int) -> float:
        """Sum of the token log-probabilities of ``sentence`` from char ``start`` on, from one
        ``/completions`` request with ``echo`` (the prompt's own logprobs) and one new token."""
        body = self._post("completions", {"model": self.config.model, "prompt": sentence,
                                          "max_tokens": 1, "echo": True, "logprobs": 1,
                                          "temperature": 0.0})
        try:
            logprobs = body["choices"][0]["logprobs"]
            offsets, values = logprobs["text_offset"], logprobs["token_logprobs"]
        except (KeyError, IndexError, TypeError):
            raise InvalidAnswer("response has no echoed prompt logprobs (does the server support "
                                "echo with logprobs on /completions?)") from None
        if not isinstance(offsets, list) or not isinstance(values, list):
            raise InvalidAnswer("logprobs text_offset / token_logprobs are not lists")
        total, counted = 0.0, 0
        for offset, value in zip(offsets, values, strict=False):
            if isinstance(offset, int) and start <= offset < len(sentence) and value is not None:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise InvalidAnswer("a token logprob is not a number")
                total += float(value)
                counted += 1
        if not counted or not np.isfinite(total):
            raise InvalidAnswer("no finite logprobs for the sentence's place words")
        return total

    def _breaker(self) -> _Breaker:
        return _BREAKERS.setdefault((self.config.base_url, self.config.model), _Breaker())

    def _failed(self, breaker: _Breaker) -> bool:
        """Count a failed request; True when that opens the breaker (announced here, once)."""
        breaker.failures += 1
        if breaker.failures >= self.config.breaker_failures and not breaker.open:
            breaker.open = True
            log.warning("LLM endpoint %s failed %d requests in a row: not asking it again in this "
                        "process; %s answers instead", self._endpoint_for_logs(), breaker.failures,
                        self.fallback.name if self.fallback is not None else "nothing")
        return breaker.open

    def _post(self, path: str, payload: dict) -> dict:
        """One request to ``base_url/path``, given up at the whole-request deadline however the
        server behaves; the parsed JSON body."""
        deadline = self.config.timeout_s
        self.stats.requests += 1
        outcome: dict = {}
        done = threading.Event()

        def exchange() -> None:
            try:
                outcome["content"] = self._exchange(path, payload, time.monotonic() + deadline)
            except BaseException as exc:  # handed to the caller's thread
                outcome["error"] = exc
            finally:
                done.set()

        # the worker thread stops by itself at its deadline check or its read timeout
        threading.Thread(target=exchange, name="llm-request", daemon=True).start()
        if not done.wait(deadline):
            raise _Retryable(f"no answer within {deadline:g} s")
        if "error" in outcome:
            raise outcome["error"]
        return outcome["content"]

    def _exchange(self, path: str, payload: dict, deadline: float) -> dict:
        headers = {"Content-Type": "application/json", "Accept-Encoding": "gzip, deflate"}
        if self.config.api_key:
            headers["Authorization"] = f"Bearer {self.config.api_key}"
        url = f"{self.config.base_url.rstrip('/')}/{path}"
        cap = self.config.max_reply_bytes
        try:
            with self._http().stream("POST", url, json=payload, headers=headers,
                                     timeout=self.config.timeout_s) as response:
                code = response.status_code
                if code in (400, 422, 500) and "response_format" in payload \
                        and _names_response_format(response):
                    raise _Refused(f"HTTP {code}")
                if code in (408, 429) or code >= 500:
                    raise _Retryable(f"HTTP {code}", _retry_after(response.headers))
                if code >= 400:
                    raise LLMError(f"HTTP {code} (check the model name and API key)")
                declared = response.headers.get("Content-Length", "")
                if declared.isdigit() and int(declared) > cap:
                    raise InvalidAnswer(f"reply of {int(declared)} bytes is over the {cap} byte cap")
                body = bytearray()
                for chunk in _decoded(response.iter_raw(), response.headers.get("Content-Encoding", "")):
                    body += chunk
                    if len(body) > cap:
                        raise InvalidAnswer(f"reply is over the {cap} byte cap (decoded)")
                    if time.monotonic() > deadline:
                        raise _Retryable(f"no answer within {self.config.timeout_s:g} s")
        except httpx.TimeoutException:
            raise _Retryable(f"no answer within {self.config.timeout_s:g} s") from None
        except httpx.HTTPError as exc:
            raise _Retryable(self._redact(f"connection failed ({type(exc).__name__}: {exc})")) \
                from None
        kind = "chat completion" if path.startswith("chat") else "completion"
        try:
            reply = json.loads(bytes(body))
        except (ValueError, RecursionError):
            reply = None
        if not isinstance(reply, dict):
            raise InvalidAnswer(f"response is not a {kind} (not a JSON object)")
        return reply

    def _http(self) -> httpx.Client:
        if self._client is None:
            self._client = httpx.Client()
        return self._client

    def _endpoint_for_logs(self) -> str:
        return self._redact(_without_query(self.config.base_url))

    def _redact(self, text: str) -> str:
        return redact_key(text, [self.config.api_key] if self.config.api_key else [])

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_client"] = None  # an HTTP client does not travel to another process
        return state

    def close(self) -> None:
        """Close the HTTP client this model made."""
        if self._client is not None:
            self._client.close()
            self._client = None


DECODED_CHUNK = 1 << 16  # bytes: the most one step of decompression makes


def _decoded(raw: Iterator[bytes], encoding: str) -> Iterator[bytes]:
    """The body of a reply as it arrives, decompressed a bounded chunk at a time, so that the reply
    cap bounds the decoded size (a small gzip reply can inflate a thousandfold)."""
    encoding = encoding.strip().lower()
    if encoding in ("", "identity"):
        yield from raw
        return
    if encoding not in ("gzip", "x-gzip", "deflate"):
        raise InvalidAnswer(f"reply in an encoding not asked for ({encoding[:30]!r})")
    inflate = zlib.decompressobj(zlib.MAX_WBITS | 32)  # a gzip or zlib header
    try:
        for chunk in raw:
            while chunk:
                yield inflate.decompress(chunk, DECODED_CHUNK)
                chunk = inflate.unconsumed_tail
    except zlib.error:
        raise InvalidAnswer(f"reply is not valid {encoding}") from None


class _Retryable(Exception):
    """A transient failure: timeout, connection error, HTTP 408 / 429 / 5xx."""

    def __init__(self, message: str, retry_after: float | None = None):
        super().__init__(message)
        self.retry_after = retry_after


class _Refused(LLMError):
    """HTTP 400 / 422 / 500 naming the response format asked: the server does not support it."""


class CircuitOpen(LLMError):
    """The endpoint failed too often in a row: this process no longer asks it."""


@dataclass
class _Breaker:
    failures: int = 0  # failed requests in a row
    open: bool = False


_BREAKERS: dict[tuple[str, str], _Breaker] = {}  # (base URL, model) -> its breaker, per process
_REFUSED_FORMATS: dict[tuple[str, str], set[str]] = {}  # (base URL, model) -> formats it refused


def _digest(request: dict) -> str:
    text = json.dumps(request, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _names_response_format(response: httpx.Response, limit: int = 65536) -> bool:
    """Whether an error reply's first ``limit`` bytes name the response format (a server that does
    not support the one asked: 400 / 422, or 500 from llama-cpp-python's server)."""
    head = bytearray()
    for chunk in response.iter_bytes():
        head += chunk
        if len(head) >= limit:
            break
    return b"response_format" in head


def _parse_top(text: str) -> dict[str, float]:
    """A validated ``{token: logprob}`` of next tokens (at least one, finite, <= 0)."""
    try:
        top = json.loads(text)
    except ValueError:
        raise InvalidAnswer("top logprobs are not JSON") from None
    if not isinstance(top, dict) or not top:
        raise InvalidAnswer("top logprobs are not a non-empty object")
    out = {}
    for token, value in top.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value <= 0 \
                or not np.isfinite(value):
            raise InvalidAnswer(f"top logprob {str(value)[:20]!r} is not a finite number <= 0")
        out[str(token)] = float(value)
    return out


def _word_logprob(top: Mapping[str, float], words: str) -> float:
    """The log-probability of the first token of ``words`` among the most likely next tokens:
    the longest listed token that starts the first word; a word none starts gets less than the
    least likely listed token (log 1/2 below it)."""
    first = words.split()[0].lower()
    best, length = None, 0
    for token, value in top.items():
        piece = token.strip().lower()
        if piece and first.startswith(piece) and len(piece) > length:
            best, length = value, len(piece)
    return best if best is not None else min(top.values()) - float(np.log(2))


def _parse_logprob(text: str) -> float:
    try:
        value = json.loads(text)
    except ValueError:
        raise InvalidAnswer("cached logprob is not JSON") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) \
            or value > 0:
        raise InvalidAnswer(f"logprob {value!r} is not a finite number <= 0")
    return float(value)


def reset_circuit_breakers() -> None:
    """Close every breaker and forget refused response formats: the endpoints are asked again
    (a long-lived process, tests)."""
    _BREAKERS.clear()
    _REFUSED_FORMATS.clear()


def _retry_after(headers: httpx.Headers) -> float | None:
    """Seconds a ``Retry-After`` header asks for (delta-seconds or an HTTP date), if any."""
    value = headers.get("Retry-After", "").strip()
    if not value:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        return max(0.0, parsedate_to_datetime(value).timestamp() - time.time())
    except (TypeError, ValueError, IndexError, OverflowError):
        return None


def _sanitized(values: tuple[str, ...], kind: str) -> dict[str, str]:
    out: dict[str, str] = {}
    seen: dict[str, str] = {}
    for v in values:
        clean = sanitize_name(v)
        if clean in seen:
            raise ConfigError(f"{kind}: {seen[clean]!r} and {v!r} are the same name in a prompt "
                              f"({clean!r})")
        seen[clean] = v
        out[v] = clean
    return out
