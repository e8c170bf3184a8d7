"""Wall time of one mission over DDS (`interpomdp ros sim` + `interpomdp ros agent`, two processes)
against the same episode in process (`interpomdp run`), as each reports it (`wall_time_s`: the
mission itself, not the process start-up). Target: DDS at most 1.5x in process.

    python benchmarks/ros_overhead.py [--method inter-pomdp] [--generate 3] [--seed 0] [--repeats 3]

Traffic stays local (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, its own ROS_DOMAIN_ID); needs the ros
extra.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys


def _cli(*args: str, env=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "interpomdp.cli", *args, "--json"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="inter-pomdp")
    ap.add_argument("--generate", default="3")
    ap.add_argument("--seed", default="0")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    mission = ["--generate", a.generate, "--seed", a.seed, "--method", a.method]
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "ROS_DOMAIN_ID": str(100 + os.getpid() % 100)}
    local, dds = [], []
    for _ in range(a.repeats):  # interleaved, so both see the same machine load
        out, _ = _cli("run", *mission).communicate()
        local.append(json.loads(out)["wall_time_s"])
        sim = _cli("ros", "sim", *mission, env=env)
        out, _ = _cli("ros", "agent", *mission, env=env).communicate()
        sim.communicate()
        dds.append(json.loads(out)["wall_time_s"])
    lo, dd = statistics.median(local), statistics.median(dds)
    print(f"{a.method} on generated-{a.generate} seed {a.seed}, median of {a.repeats}:")
    print(f"  in process  {lo:7.3f} s  ({', '.join(f'{t:.3f}' for t in local)})")
    print(f"  over DDS    {dd:7.3f} s  ({', '.join(f'{t:.3f}' for t in dds)})")
    print(f"  ratio       {dd / lo:7.2f}x (target <= 1.5x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
