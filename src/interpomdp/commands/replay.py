"""``interpomdp replay``: an episode trace as a web page that plays it."""

from __future__ import annotations

import argparse
from pathlib import Path

from interpomdp.eval.trace import read_trace


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="play an episode trace in the browser",
                       description="Turn a trace written by 'interpomdp run --trace FILE.jsonl' (or "
                                   "'interpomdp bench --trace-dir DIR') into one self-contained HTML "
                                   "page: the map, the trajectory so far, detections, the belief heat "
                                   "map, a step slider, play/pause and the per-target metrics.")
    p.add_argument("trace", metavar="FILE.jsonl",
                   help="the episode trace, or a rosbag2 folder from 'interpomdp ros sim --bag DIR'")
    p.add_argument("--html", metavar="OUT.html", type=Path,
                   help="the page to write (default: FILE.html beside the trace)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from interpomdp.viz.replay import write_replay

    trace = read_trace(_trace_file(Path(args.trace)))
    out = args.html or Path(args.trace).with_suffix(".html")
    write_replay(trace, out)
    steps = sum(e["kind"] == "step" for e in trace["events"])
    print(f"replay of {trace['header']['method']} on {trace['header']['house']} "
          f"({steps} steps): {out}")
    return 0


def _trace_file(path: Path) -> Path:
    """``path``, or for a rosbag2 folder the trace it holds, written beside it as DIR.trace.jsonl."""
    from interpomdp.ros.bag import is_bag, trace_lines

    if not is_bag(path):
        return path
    out = path.with_name(path.name + ".trace.jsonl")
    out.write_text("\n".join(trace_lines(path)) + "\n", encoding="utf-8")
    return out
