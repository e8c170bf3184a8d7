"""Fuzz the house loader and ``house validate`` with thousands of hostile variants of real houses,
or ``interpomdp replay`` with hostile variants of an episode trace (``--format trace``).

The cases and the check are those of ``tests/test_fuzz.py`` (``tests/house_fuzz.py``): every case
must be accepted or refused with the project's own error, within 5 s and 1 GB. Prints the counts:

    python benchmarks/fuzz.py --cases 3000 [--format house|trace] [--jobs 2] [--seed 0]

Exit status 1 when any case raised another exception or went over a bound.
"""

from __future__ import annotations

import argparse
import multiprocessing
import resource
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402
from hypothesis import seed as hypothesis_seed  # noqa: E402

import house_fuzz  # noqa: E402


def run_job(job: tuple[int, int, str]) -> dict:
    """``cases`` cases of ``fmt`` drawn from hypothesis seed ``seed``: counts, extremes, unexpected
    details."""
    seed, cases, fmt = job
    counts: Counter = Counter()
    worst = {"seconds": 0.0, "bytes": 0}
    unexpected: list[str] = []
    with tempfile.TemporaryDirectory(prefix="interpomdp-fuzz-") as folder:

        @hypothesis_seed(seed)
        @settings(max_examples=cases, deadline=None, database=None, phases=[Phase.generate],
                  suppress_health_check=list(HealthCheck))
        @given(case=house_fuzz.FORMATS[fmt]())
        def one(case):
            outcome = house_fuzz.run_case(case, Path(folder))
            counts[outcome.kind] += 1
            counts[case.how] += 1
            counts["over time"] += outcome.seconds > house_fuzz.MAX_SECONDS
            counts["over memory"] += outcome.peak_bytes > house_fuzz.MAX_BYTES
            if outcome.seconds > worst["seconds"]:
                worst["slowest"] = f"{case.how} mutation of {case.house}, {len(case.content)} bytes, " \
                                   f"{outcome.kind}: {outcome.detail[:160]}"
            worst["seconds"] = max(worst["seconds"], outcome.seconds)
            worst["bytes"] = max(worst["bytes"], outcome.peak_bytes)
            if outcome.kind == "unexpected" and len(unexpected) < 10:
                unexpected.append(f"{case.house} ({case.how}): {outcome.detail}")

        one()
    worst["process_peak"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"counts": counts, "worst": worst, "unexpected": unexpected}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=3000, help="cases in all (default 3000)")
    parser.add_argument("--format", choices=sorted(house_fuzz.FORMATS), default="house",
                        help="what to fuzz: house files (house validate) or episode traces "
                             "(replay); default house")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="first hypothesis seed (default 0)")
    args = parser.parse_args()
    if args.cases < 1 or args.jobs < 1:
        parser.error("--cases and --jobs must be at least 1")
    share = [args.cases // args.jobs + (i < args.cases % args.jobs) for i in range(args.jobs)]
    jobs = [(args.seed + i, n, args.format) for i, n in enumerate(share) if n]
    t0 = time.perf_counter()
    if len(jobs) == 1:
        results = [run_job(jobs[0])]
    else:
        with multiprocessing.get_context("fork").Pool(len(jobs)) as pool:
            results = pool.map(run_job, jobs)
    elapsed = time.perf_counter() - t0
    counts = sum((r["counts"] for r in results), Counter())
    slowest, slowest_case = max((r["worst"]["seconds"], r["worst"].get("slowest", "")) for r in results)
    most = max(r["worst"]["bytes"] for r in results)
    process_peak = max(r["worst"]["process_peak"] for r in results)
    houses = "an episode trace (Greedy in the two-room house)" if args.format == "trace" else \
        ", ".join(name for name, _, _ in house_fuzz.base_houses())
    total = counts["accepted"] + counts["refused"] + counts["unexpected"]
    print(f"{total} cases ({counts['fields']} field mutations, {counts['text']} text mutations) "
          f"of {houses}; {elapsed:.0f} s with {len(jobs)} job(s), seeds {args.seed}.."
          f"{args.seed + len(jobs) - 1}")
    print(f"accepted {counts['accepted']}, refused with the project's error {counts['refused']}, "
          f"unexpected exceptions {counts['unexpected']}")
    print(f"over {house_fuzz.MAX_SECONDS:g} s: {counts['over time']}, over "
          f"{house_fuzz.MAX_BYTES / 2**30:g} GB: {counts['over memory']}; slowest case "
          f"{slowest:.2f} s; largest rise of a process's peak memory in one case "
          f"{most / 2**20:.0f} MiB, peak of a fuzzing process {process_peak / 2**20:.0f} MiB")
    print(f"slowest case: {slowest_case}")
    for line in (u for r in results for u in r["unexpected"]):
        print(f"unexpected: {line}")
    return 1 if counts["unexpected"] or counts["over time"] or counts["over memory"] else 0


if __name__ == "__main__":
    sys.exit(main())
