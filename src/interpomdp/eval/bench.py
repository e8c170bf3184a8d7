"""The benchmark of the paper's Table I: every (house, trial, method) episode, resumable.

An episode is fixed by its house and trial: the trial number is the episode seed, so every method
meets the same start pose, targets and clutter. Each finished episode is appended to
``DIR/episodes.jsonl`` at once (one JSON object per line, flushed), so an interrupted bench loses
only the episodes that were running, and ``resume`` skips every (house, trial, method) already
there. The outputs (``table.md``, ``summary.json``, ``aggregate.png``) are made from that file
alone.

One bench at a time writes a folder (``DIR/.lock``, held while it runs, removed at its end). On resume,
a torn last line (a crash mid-write) is dropped and its episode run again; any other bad line (not JSON, a
record of the wrong shape, an episode recorded twice) is moved to ``DIR/episodes.rejected.jsonl``
and named by its line number in a warning, never averaged. Houses, episodes and methods with their
options are checked before the first episode runs (:func:`check_bench`).
"""

from __future__ import annotations

import dataclasses
import fcntl
import functools
import hashlib
import inspect
import json
import logging
import numbers
import os
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from interpomdp.agents import AGENTS, agent_class
from interpomdp.errors import ConfigError, InterPOMDPError, did_you_mean
from interpomdp.eval.executors import DASHBOARD, dask_client, run_dask, run_serial
from interpomdp.eval.runner import RunConfig, run_episode
from interpomdp.files import check_writable
from interpomdp.sim.simulator import SimConfig
from interpomdp.world.episode import EpisodeConfig, episode_for
from interpomdp.world.grid import CELL_M, HouseGrid
from interpomdp.world.houses import load_grid

log = logging.getLogger(__name__)

EPISODES = "episodes.jsonl"
REJECTED = "episodes.rejected.jsonl"
CONFIG = "bench.json"
LOCK = ".lock"
GENERATED_PREFIX = "generated-"  # "generated-SEED[:MIN-MAX]", the generated house's own name
LEGACY_PREFIX = "generated:"  # how benches written by earlier versions name them
GENERATED_SEED_BASE = 10_000  # bench houses; the learned model trains on seeds from 0
DEFAULT_METHODS = ("oracle", "csg-tl", "cos-pomdp", "inter-pomdp")
MAX_EPISODES = 20_000  # houses x trials x methods; the paper's bench has 200


@dataclass(frozen=True)
class BenchConfig:
    """What every episode of one bench shares (recorded in ``DIR/bench.json``)."""

    trials: int = 5
    num_targets: int = 3
    step_limit: int = 2000
    cell: float = CELL_M
    methods: tuple[str, ...] = DEFAULT_METHODS
    agent_options: dict = field(default_factory=dict)  # method -> constructor options
    trace_dir: str | None = None  # write each episode's trace here (see interpomdp.eval.trace)
    max_episodes: int = MAX_EPISODES  # a larger bench is refused (a typo in --trials)

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ConfigError(f"--trials must be at least 1, got {self.trials}")
        if self.num_targets < 1:
            raise ConfigError(f"--num-targets must be at least 1, got {self.num_targets}")
        if not self.methods:
            raise ConfigError("no method to benchmark")
        for m in self.methods:
            if base_method(m) not in AGENTS:
                hint = did_you_mean(base_method(m), AGENTS)
                raise ConfigError(f"unknown method {m!r} in --methods{hint}; choose from "
                                  f"{', '.join(AGENTS)} (a variant is NAME@LABEL)")
        if len(set(self.methods)) != len(self.methods):
            raise ConfigError(f"a method is listed twice in --methods: {', '.join(self.methods)}")
        for method, options in self.agent_options.items():
            _check_options(base_method(method), options)

    def run_config(self, method: str) -> RunConfig:
        return RunConfig(episode=EpisodeConfig(num_targets=self.num_targets),
                         sim=SimConfig(step_limit=self.step_limit), cell=self.cell,
                         agent_options=dict(self.agent_options.get(method, {})))

    def episode_fields(self) -> dict:
        """The settings that change an episode's outcome; a resumed bench must share them."""
        return {"num_targets": self.num_targets, "step_limit": self.step_limit, "cell": self.cell,
                "agent_options": self.agent_options}


def base_method(label: str) -> str:
    """The registry name of a method label: ``inter-pomdp@no-qinit`` -> ``inter-pomdp``.

    A label ``NAME@VARIANT`` is the method NAME with its own ``--agent-option``s (an ablation)."""
    return label.split("@", 1)[0]


def _check_options(method: str, options: dict) -> None:
    """Reject an option the method's constructor does not take, before any episode runs."""
    cls = agent_class(method)
    params = inspect.signature(cls.__init__).parameters
    defaults = {k: p.default for k, p in params.items()
                if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) and k not in ("self", "episode")}
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        if not hasattr(cls, "OPTIONS"):  # an options dataclass names what the overrides may be
            return
        defaults.update({f.name: f.default for f in dataclasses.fields(cls.OPTIONS)})
    for key, value in options.items():
        if key not in defaults:
            known = ", ".join(defaults) or "none"
            raise ConfigError(f"method {method!r} has no option {key!r} (its options: {known})")
        default = defaults[key]
        if default is dataclasses.MISSING:
            default = None
        if not _same_kind(value, default):
            raise ConfigError(f"method {method!r} option {key!r}: expected a "
                              f"{type(default).__name__} like its default {default!r}, got "
                              f"{value!r:.60}")


def _same_kind(value, default) -> bool:
    """Whether an option value has the kind of its default (any value where the default is None)."""
    if default is inspect.Parameter.empty or default is None:
        return True
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, (tuple, list)):
        return isinstance(value, (tuple, list))
    if isinstance(default, numbers.Real):
        return isinstance(value, numbers.Real) and (isinstance(default, float)
                                                   or isinstance(value, numbers.Integral))
    return isinstance(value, type(default))


@dataclass(frozen=True)
class Task:
    house: str  # a house JSON path, or "generated-SEED[:MIN-MAX]"
    trial: int
    method: str
    name: str = field(default="", compare=False)  # the house's distinct name in its bench's files

    @property
    def key(self) -> tuple[str, int, str]:
        return self.house, self.trial, self.method


# -- houses -------------------------------------------------------------------------------------


def house_refs(paths: Sequence[str | Path] = (), generate: int | None = None,
               rooms: tuple[int, int] | None = None, first_seed: int = GENERATED_SEED_BASE) -> list[str]:
    """The bench's houses: JSON files (folders are expanded to their ``*.json``) or ``generate``
    generated houses (seeds ``first_seed`` on, ``rooms`` = (min, max) rooms)."""
    if paths and generate:
        raise ConfigError("give --houses or --generate, not both")
    refs: list[str] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            found = sorted(path.glob("*.json"))
            if not found:
                raise ConfigError(f"{path}: no house JSON files in this folder")
            refs.extend(str(f) for f in found)
        elif path.is_file():
            refs.append(str(path))
        else:
            raise ConfigError(f"{path}: no such house file or folder")
    if generate:
        if generate < 1:
            raise ConfigError(f"--generate must be at least 1, got {generate}")
        suffix = "" if rooms is None else f":{rooms[0]}-{rooms[1]}"
        if first_seed < 0:
            raise ConfigError(f"--house-seed must be at least 0, got {first_seed}")
        refs.extend(f"{GENERATED_PREFIX}{first_seed + i}{suffix}" for i in range(generate))
    if not refs:
        raise ConfigError("no houses: give --houses PATH... or --generate N")
    return refs


def parse_rooms(text: str) -> tuple[int, int]:
    """``"8-12"`` -> (8, 12)."""
    try:
        lo, hi = (int(v) for v in text.split("-"))
    except ValueError:
        raise ConfigError(f"--rooms must look like MIN-MAX (e.g. 8-12), got {text!r}") from None
    if not 1 <= lo <= hi:
        raise ConfigError(f"--rooms needs 1 <= MIN <= MAX, got {text!r}")
    return lo, hi


@functools.lru_cache(maxsize=8)
def house_grid(ref: str, cell: float = CELL_M) -> HouseGrid:
    """The rasterised house of a reference (cached per process: workers reuse it across trials)."""
    prefix = next((p for p in (GENERATED_PREFIX, LEGACY_PREFIX) if ref.startswith(p)), None)
    if prefix is None:
        return load_grid(ref, cell=cell)
    parts = ref[len(prefix):].split(":")
    try:
        seed = int(parts[0])
    except ValueError:
        raise ConfigError(f"bad generated house reference {ref!r}") from None
    if len(parts) == 1:
        return load_grid(generate=seed, cell=cell)
    from interpomdp.world.generator import GeneratorConfig, generated_house

    lo, hi = parse_rooms(parts[1])
    grid = HouseGrid.from_house(generated_house(seed, GeneratorConfig(min_rooms=lo, max_rooms=hi)),
                                cell)
    grid.check_connected()
    return grid


# -- episodes -----------------------------------------------------------------------------------


def trace_path(trace_dir: str | Path, task: Task) -> Path:
    """Where ``--trace-dir`` puts one episode's trace: DIR/HOUSE_trialT_METHOD.jsonl, HOUSE the
    house's distinct name in the bench (:func:`~interpomdp.eval.report.house_names`)."""
    name = f"{task.name or task.house}_trial{task.trial}_{task.method}"
    return Path(trace_dir) / f"{_file_safe(name)}.jsonl"


def _file_safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.@-]+", "_", text)


def run_task(task: Task, config: BenchConfig) -> dict:
    """Run one episode and return its JSON record (the worker function)."""
    grid = house_grid(task.house, config.cell)
    trace = None if config.trace_dir is None else trace_path(config.trace_dir, task)
    outcome = run_episode(grid, base_method(task.method), task.trial,
                          config.run_config(task.method), trace=trace)
    record = dict(outcome.result)
    record.update(method=task.method, house_ref=task.house, trial=task.trial,
                  num_targets=config.num_targets)
    return record


class EpisodeLog:
    """``DIR/episodes.jsonl``: one finished episode per line, appended and flushed at once."""

    def __init__(self, path: Path):
        self.path = path

    def text(self) -> str:
        """The log as it is on disk ("" before the first episode)."""
        if not self.path.exists():
            return ""
        try:
            return self.path.read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            what = "is a folder, not an episode log" if self.path.is_dir() else \
                f"cannot be read ({exc.strerror or exc})"
            raise ConfigError(f"{self.path}: {what}; move it away or choose another --out") from None

    def lines(self) -> list[str]:
        return self.text().splitlines()

    def read(self) -> list[dict]:
        """Every good record (bad lines are skipped: :meth:`recover` sets them aside)."""
        return self._scan()[0]

    def _scan(self) -> tuple[list[dict], list[tuple[int, str, str]]]:
        """(good records, [(line number, line, problem)]); a torn last line is neither."""
        text = self.text()
        lines = text.splitlines()
        records, bad, seen = [], [], {}
        for n, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except (json.JSONDecodeError, RecursionError):
                if n == len(lines) and not text.endswith("\n"):
                    continue  # torn by a crash mid-write: the episode runs again
                bad.append((n, line, "not a JSON object"))
                continue
            problem = record_problem(record)
            if problem is None and record_key(record) in seen:
                problem = f"repeats the episode of line {seen[record_key(record)]}"
            if problem is not None:
                bad.append((n, line, problem))
                continue
            seen[record_key(record)] = n
            records.append(record)
        return records, bad

    def recover(self) -> list[tuple[int, str]]:
        """Make the log fit to append to: drop a torn last line, move every bad line to
        ``episodes.rejected.jsonl`` (with its line number and problem) and warn about each.
        Returns the (line number, problem) pairs set aside."""
        text = self.text()
        if not text:
            return []
        records, bad = self._scan()
        torn = bool(text) and not text.endswith("\n")
        if not bad and not torn:
            return []
        if bad:
            rejected = self.path.with_name(REJECTED)
            with rejected.open("a", encoding="utf-8") as f:
                for n, line, problem in bad:
                    f.write(json.dumps({"line": n, "problem": problem, "text": line}) + "\n")
            log.warning("%s: %d bad line(s) set aside in %s: %s", self.path, len(bad), rejected,
                        "; ".join(f"line {n}: {problem}" for n, _, problem in bad))
        if torn:
            log.warning("%s: dropped a torn last line (its episode runs again)", self.path)
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in records),
                       encoding="utf-8")
        os.replace(tmp, self.path)
        return [(n, problem) for n, _, problem in bad]

    def append(self, record: dict) -> None:
        with self.path.open("a", encoding="utf-8") as f:
            f.write(json.dumps(record, sort_keys=True) + "\n")
            f.flush()
            os.fsync(f.fileno())


def record_key(record: dict) -> tuple[str, int, str]:
    return record["house_ref"], int(record["trial"]), record["method"]


RECORD_FIELDS = {"house_ref": str, "house": str, "method": str, "success": bool, "total": dict,
                 "targets": list, "decisions": numbers.Integral,
                 "planning_time_s": numbers.Real}


def record_problem(record) -> str | None:
    """What makes ``record`` unfit for the outputs (``None`` when it is a whole episode record)."""
    if not isinstance(record, dict):
        return f"a JSON {type(record).__name__}, not an episode record"
    trial = record.get("trial")
    if isinstance(trial, bool) or not isinstance(trial, int) or trial < 0:
        return f"trial {trial!r:.40} is not a trial number"
    for key, kind in RECORD_FIELDS.items():
        value = record.get(key)
        if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
            return f"field {key!r} is {value!r:.40}, expected {kind.__name__}"
    from interpomdp.eval.report import METRICS

    for where in (record["total"], *record["targets"]):
        if not isinstance(where, dict) or not all(
                isinstance(where.get(k), numbers.Real) and not isinstance(where.get(k), bool)
                for k in METRICS):
            return f"a target or total lacks the metrics {', '.join(METRICS)}"
    return None


@dataclass
class BenchResult:
    records: list[dict]  # the bench's episodes, in (house, trial, method) order
    ran: int  # episodes run by this call
    skipped: int  # episodes already in the log (resume)
    failed: list[tuple[Task, str]]  # episodes that raised, with the error
    set_aside: list[tuple[int, str]] = field(default_factory=list)  # bad log lines: (line, problem)


def plan_tasks(houses: Sequence[str], config: BenchConfig) -> list[Task]:
    """Every episode of the bench; each house named apart from the others (``a/h``, ``b/h``), and
    two names that only their punctuation tells apart (``x y``, ``x_y``) given a short hash of
    their reference in trace file names."""
    from interpomdp.eval.report import house_names

    names = house_names(houses)
    safe = [_file_safe(names[h]) for h in houses]
    for i, h in enumerate(houses):
        if safe.count(safe[i]) > 1:
            names[h] = f"{names[h]}-{hashlib.sha1(h.encode()).hexdigest()[:8]}"
    tasks = [Task(h, t, m, names[h]) for h in houses for t in range(config.trials)
             for m in config.methods]
    if config.trace_dir is not None:
        seen: dict[Path, Task] = {}
        for task in tasks:
            other = seen.setdefault(trace_path(config.trace_dir, task), task)
            if other is not task:
                raise ConfigError(f"--trace-dir: methods {other.method!r} and {task.method!r} would "
                                  f"write the same trace file {trace_path(config.trace_dir, task).name}; "
                                  "give them labels that differ in letters or digits")
    return tasks


def check_size(houses: Sequence[str], config: BenchConfig) -> None:
    """Refuse a bench of more episodes than ``config.max_episodes`` (a typo like --trials 100000
    would check and run them for days)."""
    count = len(houses) * config.trials * len(config.methods)
    if count > config.max_episodes:
        raise ConfigError(f"{count:,} episodes ({len(houses)} houses x {config.trials} trials x "
                          f"{len(config.methods)} methods) is more than --max-episodes "
                          f"{config.max_episodes:,}; raise it to run them all")


def check_trace_dir(trace_dir: str | Path | None) -> None:
    """``--trace-dir`` must be a folder this process can write, or one it can create; checked
    before any episode, creating nothing."""
    if trace_dir is not None:
        check_writable(trace_dir, "--trace-dir", folder=True)


def run_bench(houses: Sequence[str], config: BenchConfig, out: str | Path, workers: int = 1,
              scheduler: str | None = None, resume: bool = False, progress: bool = False,
              fn=run_task, dashboard: str | None = DASHBOARD,
              on_dashboard: Callable[[str], None] | None = None) -> BenchResult:
    """Run every missing episode of the bench and write its outputs into ``out``.

    Args:
        houses: house references (:func:`house_refs`).
        config: trials, targets, methods and the settings every episode shares.
        out: the output folder (created; locked while the bench runs).
        workers: local worker processes; 1 runs in this process.
        scheduler: a Dask scheduler address; the episodes then run on that cluster.
        resume: keep the episodes already in ``out/episodes.jsonl`` and run only the rest.
        progress: show a tqdm progress bar on stderr.
        fn: the function run per episode (``fn(task, config) -> record``), for instrumentation.
        dashboard, on_dashboard: the local Dask cluster's dashboard address and a function told
            its link (:func:`~interpomdp.eval.executors.dask_client`).

    An episode that raises the project's own error (bad input) stops the bench with that error;
    any other failure is reported in ``failed`` and the bench goes on.
    """
    check_size(houses, config)
    tasks = plan_tasks(houses, config)
    if scheduler is None:  # on a cluster the workers write the traces, wherever they run
        check_trace_dir(config.trace_dir)
    workers = _capped(workers) if scheduler is None else workers
    out = _output_folder(out)
    with _locked(out):
        episodes = EpisodeLog(out / EPISODES)
        _check_config(out / CONFIG, config, resume, episodes)
        set_aside = episodes.recover() if resume else []
        check_bench(houses, config)
        _write_config(out / CONFIG, config)
        done = {record_key(r) for r in episodes.read()}
        todo = [t for t in tasks if t.key not in done]
        failed: list[tuple[Task, str]] = []
        calls = [(t, config) for t in todo]
        bar = _progress(len(tasks), len(tasks) - len(todo), progress)
        try:
            for i, record, error in _execute(fn, calls, workers, scheduler, dashboard, on_dashboard):
                if isinstance(error, InterPOMDPError):
                    raise error
                if error is None:
                    episodes.append(record)
                else:
                    failed.append((todo[i], f"{type(error).__name__}: {error}"))
                bar.update(1)
        finally:
            bar.close()
        wanted = {t.key: n for n, t in enumerate(tasks)}
        records = sorted((r for r in episodes.read() if record_key(r) in wanted),
                         key=lambda r: wanted[record_key(r)])
        from interpomdp.eval.report import write_outputs

        write_outputs(records, config, out)
    return BenchResult(records, len(todo) - len(failed), len(tasks) - len(todo), failed, set_aside)


def check_bench(houses: Sequence[str], config: BenchConfig) -> None:
    """Try what every episode needs before the first runs: each house loads, holds the episode of
    each trial (enough target types, a start), and each method builds with its options. Raises the
    first problem as the project's own error."""
    first = None
    for ref in houses:
        grid = house_grid(ref, config.cell)
        for trial in range(config.trials):
            episode = episode_for(grid, trial, config.run_config(config.methods[0]).episode_config)
            first = first or episode
    for method in config.methods:
        cls = agent_class(base_method(method))
        options = dict(config.agent_options.get(method, {}))
        if getattr(cls, "privileged", False):
            options["episode"] = first
        try:
            cls(**options)
        except InterPOMDPError:
            raise
        except Exception as exc:  # a bad option value the constructor refused
            raise ConfigError(f"method {method!r} cannot be built with its options "
                              f"({type(exc).__name__}: {exc})") from None


def _output_folder(out: str | Path) -> Path:
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot create the folder ({exc.strerror or exc})") from None
    return out


@contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold ``out/.lock`` for the bench: a second bench on the same folder stops at once."""
    with (out / LOCK).open("a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            raise ConfigError(f"{out}: another bench is writing to this folder (pid {holder}); "
                              "wait for it to end or choose another --out") from None
        f.seek(0)
        f.truncate()
        f.write(str(os.getpid()))
        f.flush()
        try:
            yield
        finally:
            # removed while still held, so that no empty lock file stays behind
            (out / LOCK).unlink(missing_ok=True)
            fcntl.flock(f, fcntl.LOCK_UN)


def _capped(workers: int) -> int:
    """``workers``, at most the cores this process may use (more only compete for them)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    if workers > cores:
        log.warning("--workers %d is more than the %d cores of this machine: using %d", workers,
                    cores, cores)
    return min(workers, cores)


def _execute(fn, calls, workers: int, scheduler: str | None, dashboard: str | None,
             on_dashboard) -> Iterable:
    if not calls:
        return
    if scheduler is None and workers <= 1:
        yield from run_serial(fn, calls)
        return
    with dask_client(workers, scheduler, dashboard, on_dashboard) as client:
        yield from run_dask(client, fn, calls)


def _check_config(path: Path, config: BenchConfig, resume: bool, episodes: EpisodeLog) -> None:
    wanted = config.episode_fields()
    if resume and path.exists():
        try:
            stored = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise ConfigError(f"{path}: not a bench settings file ({type(exc).__name__}); remove it "
                              "to start this bench afresh") from None
        if not isinstance(stored, dict):
            raise ConfigError(f"{path}: not a bench settings file (a JSON "
                              f"{type(stored).__name__}, expected an object)")
        differs = {k: (stored.get(k), v) for k, v in wanted.items() if stored.get(k) != v}
        if differs:
            detail = "; ".join(f"{k}: {a!r} there, {b!r} now" for k, (a, b) in differs.items())
            raise ConfigError(f"{path}: cannot resume a bench with other settings ({detail})")
    elif not resume and any(line.strip() for line in episodes.lines()):
        raise ConfigError(f"{episodes.path} already holds episodes: pass --resume to continue "
                          "that bench, or choose another --out")


def _write_config(path: Path, config: BenchConfig) -> None:
    try:
        path.write_text(json.dumps({**config.episode_fields(), "trials": config.trials,
                                    "methods": list(config.methods)}, indent=2, sort_keys=True))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write the bench settings ({exc.strerror or exc})") from None


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, disable=not enabled, unit="episode",
                desc="bench", dynamic_ncols=True)

