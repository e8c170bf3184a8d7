"""Hostile variants of real house files, and the check every one must pass: ``house validate``
either accepts the file or refuses it with the project's own error, within 5 s and 1 GB (the rise
of the process's peak resident memory over its size when the case starts).

Trace cases (``trace_cases``) do the same to an episode trace (any of its records, or its text), and
``interpomdp replay`` must write the page or refuse the trace with the project's error.

Used by ``tests/test_fuzz.py`` (a few hundred cases in CI) and ``benchmarks/fuzz.py`` (thousands).
A case mutates one real house (the shared ProcTHOR houses, else the synthetic two-room house)
field by field (delete a field, put a hostile value in it, scale a number, reorder, duplicate or
copy list entries and values) or as text (truncate, cut, duplicate, insert JSON punctuation or
odd characters, blow a number up to thousands of digits).
"""

from __future__ import annotations

import contextlib
import copy
import functools
import io
import json
import resource
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from hypothesis import strategies as st

from house_fixtures import json_paths, real_house_paths, two_room_house
from interpomdp.cli import main

MAX_SECONDS = 5.0
MAX_BYTES = 1 << 30
HANG_SECONDS = 30  # a case still running after this is stopped and counted over time

DEEP = [[]]
for _ in range(400):
    DEEP = [DEEP]

HOSTILE = st.one_of(
    st.none(), st.booleans(),
    st.integers(min_value=-10**6, max_value=10**6),
    st.sampled_from([10**400, -(10**400), 2**63, -1, 0]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([999.9, -999.9, 1000.1, 1e-9, 1e308, -0.0, 0.25]),
    st.text(max_size=12),
    st.sampled_from(["", "x" * 10_000, "exterior", "room|1", "room|2", "wall|exterior|0|0|1|1",
                     "Kitchen", "Bathroom", "Floor", "\u0000", "\ud7ff\u2028"]),
    st.lists(st.integers(-3, 3), max_size=3),
    st.dictionaries(st.sampled_from(["x", "y", "z", "id"]), st.floats(-20, 20), max_size=3),
    st.just(DEEP),
    st.just([{}] * 3),
)
PUNCTUATION = st.sampled_from([*'{}[],:"-.eE0123456789 \\', "\u0000", "\u00e9", "\ud83c"])


@functools.lru_cache(maxsize=1)
def base_houses() -> tuple[tuple[str, dict, tuple], ...]:
    """(name, parsed JSON, every path into it) of each house the cases mutate."""
    sources = [(p.stem, json.loads(p.read_text(encoding="utf-8"))) for p in real_house_paths()]
    sources = sources or [("two-room", two_room_house())]
    return tuple((name, data, tuple(json_paths(data))) for name, data in sources)


@functools.lru_cache(maxsize=1)
def base_trace() -> tuple[list, tuple]:
    """(records, every path into them) of the trace the trace cases mutate: a Greedy episode in
    the synthetic two-room house (small, with a belief at each decision)."""
    import tempfile

    from interpomdp.eval.runner import run_episode
    from interpomdp.world.grid import HouseGrid
    from interpomdp.world.procthor import house_from_json

    grid = HouseGrid.from_house(house_from_json(two_room_house(), name="two-room"))
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "trace.jsonl"
        run_episode(grid, "greedy", 0, trace=out)
        records = [json.loads(line) for line in out.read_text(encoding="utf-8").splitlines()]
    return records, tuple(json_paths(records))


@dataclass(frozen=True)
class Case:
    house: str
    how: str  # "fields" or "text"
    content: bytes
    format: str = "house"  # or "trace"


@st.composite
def cases(draw) -> Case:
    name, base, paths = draw(st.sampled_from(base_houses()))
    if draw(st.booleans()):
        data = copy.deepcopy(base)
        for _ in range(draw(st.integers(1, 3))):
            _mutate(draw, data, paths)
        try:
            text = json.dumps(data)
        except (ValueError, RecursionError):  # a path made the structure cyclic or too deep
            text = json.dumps(base)
        return Case(name, "fields", text.encode("utf-8", errors="surrogatepass"))
    text = json.dumps(base)
    for _ in range(draw(st.integers(1, 3))):
        text = _mutate_text(draw, text)
    return Case(name, "text", text.encode("utf-8", errors="surrogatepass"))


@st.composite
def trace_cases(draw) -> Case:
    base, paths = base_trace()
    if draw(st.booleans()):
        records = copy.deepcopy(base)
        for _ in range(draw(st.integers(1, 3))):
            _mutate(draw, records, paths)
        try:
            text = "\n".join(json.dumps(r) for r in records) + "\n"
        except (ValueError, RecursionError):
            text = "\n".join(json.dumps(r) for r in base) + "\n"
        return Case("trace", "fields", text.encode("utf-8", errors="surrogatepass"), "trace")
    text = "\n".join(json.dumps(r) for r in base) + "\n"
    for _ in range(draw(st.integers(1, 3))):
        text = _mutate_text(draw, text)
    return Case("trace", "text", text.encode("utf-8", errors="surrogatepass"), "trace")


FORMATS = {"house": cases, "trace": trace_cases}


def _mutate(draw, data: dict | list, paths: tuple) -> None:
    path = draw(st.sampled_from(paths))
    parent = _at(data, path[:-1])
    if not isinstance(parent, (dict, list)) or not _has(parent, path[-1]):
        return  # an earlier mutation moved this path
    key = path[-1]
    value = parent[key]
    op = draw(st.sampled_from(["delete", "hostile", "hostile", "scale", "swap", "duplicate",
                               "copy"]))
    if op == "delete":
        del parent[key]
    elif op == "hostile":
        parent[key] = copy.deepcopy(draw(HOSTILE))
    elif op == "scale" and isinstance(value, (int, float)) and not isinstance(value, bool):
        parent[key] = value * draw(st.sampled_from([-1, 0, 2, 100, 1e6, 1e-6]))
    elif op == "swap" and isinstance(value, list) and len(value) >= 2:
        i, j = draw(st.integers(0, len(value) - 1)), draw(st.integers(0, len(value) - 1))
        value[i], value[j] = value[j], value[i]
    elif op == "duplicate" and isinstance(value, list) and value:
        value.append(copy.deepcopy(value[draw(st.integers(0, len(value) - 1))]))
    elif op == "copy":  # another field's value here: duplicate ids, rooms swapped, ...
        source = _at(data, draw(st.sampled_from(paths)))
        if source is not None and source is not parent:
            parent[key] = copy.deepcopy(source)


def _has(container, key) -> bool:
    if isinstance(container, dict):
        return key in container
    return isinstance(container, list) and isinstance(key, int) and 0 <= key < len(container)


def _at(data, path):
    """The value at ``path`` in ``data``, or ``None`` when an earlier mutation moved it."""
    for k in path:
        if not _has(data, k):
            return None
        data = data[k]
    return data


def _mutate_text(draw, text: str) -> str:
    n = len(text)
    i = draw(st.integers(0, n))
    op = draw(st.sampled_from(["truncate", "cut", "insert", "insert", "repeat", "digits"]))
    if op == "truncate":
        return text[:i]
    if op == "cut":
        return text[:i] + text[i + draw(st.integers(1, 200)):]
    if op == "insert":
        return text[:i] + "".join(draw(st.lists(PUNCTUATION, min_size=1, max_size=4))) + text[i:]
    if op == "repeat":
        return text[:i] + text[i:i + draw(st.integers(1, 400))] * draw(st.integers(2, 5)) + text[i:]
    digit = text.find(": ", i)
    if digit < 0:
        return text
    return text[:digit + 2] + "7" * draw(st.sampled_from([400, 5000])) + text[digit + 2:]


def _rss_bytes() -> int:
    """This process's resident memory now (Linux)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize()


@dataclass(frozen=True)
class Outcome:
    kind: str  # "accepted", "refused" (the project's error) or "unexpected"
    seconds: float
    peak_bytes: int  # peak resident memory over the process's size at the start
    detail: str = ""

    @property
    def within_bounds(self) -> bool:
        return self.seconds <= MAX_SECONDS and self.peak_bytes <= MAX_BYTES


class _Hang(Exception):
    pass


@functools.lru_cache(maxsize=1)
def _warm_up(folder: Path) -> None:
    """Validate one base house untimed: the imports of a first command are not a case's cost."""
    path = folder / "warm-up.json"
    path.write_text(json.dumps(base_houses()[0][1]))
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        main(["house", "validate", str(path)])


def run_case(case: Case, folder: Path) -> Outcome:
    """``interpomdp house validate`` on the case's file (``interpomdp replay`` on a trace), timed,
    its peak memory traced."""
    _warm_up(folder)
    path = folder / f"{case.house}.{'jsonl' if case.format == 'trace' else 'json'}"
    path.write_bytes(case.content)
    command = ["replay", str(path), "--html", str(folder / "replay.html")] \
        if case.format == "trace" else ["house", "validate", str(path)]
    out, err = io.StringIO(), io.StringIO()

    def hang(*_):
        raise _Hang

    previous = signal.signal(signal.SIGALRM, hang)
    signal.alarm(HANG_SECONDS)
    start_rss = _rss_bytes()
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(command)
        kind, detail = ("accepted" if code == 0 else "refused"), err.getvalue().strip()
        if code not in (0, 1) or "Traceback" in detail:
            kind = "unexpected"
    except _Hang:
        kind, detail = "unexpected", f"still running after {HANG_SECONDS} s"
    except BaseException as exc:  # anything but the project's error, which main prints
        kind, detail = "unexpected", f"{type(exc).__name__}: {str(exc)[:300]}"
    finally:
        seconds = time.perf_counter() - t0
        peak = max(0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - start_rss)
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    return Outcome(kind, seconds, peak, detail)
