"""A bench episode function that kills its worker process the first time it meets one episode
(imported by Dask workers in ``test_bench.py`` through PYTHONPATH)."""

from __future__ import annotations

import os
from pathlib import Path

from interpomdp.eval.bench import run_task


def die_once(task, config):
    """Log the call, kill the process on the first call of the marked episode, else run it."""
    folder = Path(os.environ["BENCH_FAULTS_DIR"])
    with (folder / "calls.log").open("a") as f:
        f.write(f"{task.house}|{task.trial}|{task.method}\n")
    marker = folder / "died"
    if task.trial == 0 and task.method == "random" and not marker.exists():
        marker.write_text("x")
        os._exit(1)
    return run_task(task, config)
