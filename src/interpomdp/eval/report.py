"""The bench's outputs from its episode records: ``summary.json``, ``table.md`` (the paper's Table I
layout) and ``aggregate.png`` (its Figure 3).

Means are over every episode of a method, failed ones included (a failed episode counts the steps
it spent until it gave up or ran out). ``summary.json`` holds only quantities that a rerun
reproduces exactly (no wall-clock times), so an interrupted and resumed bench writes the same file
as an uninterrupted one; timings go to ``table.md``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

METRICS = ("collisions", "nav_steps", "detections")
METRIC_NAMES = {"collisions": "Collision Counts", "nav_steps": "Navigation Steps",
                "detections": "Detection Counts"}
METHOD_NAMES = {"csg-tl": "CSG-TL", "cos-pomdp": "COS-POMDP", "inter-pomdp": "Inter-POMDP",
                "oracle": "Oracle", "greedy": "Greedy", "random": "Random", "one-step": "One-step"}
HOUSES_PER_TABLE = 3  # Table I shows three scenes side by side


def display_name(label: str) -> str:
    """``inter-pomdp@no-qinit`` -> ``Inter-POMDP (no-qinit)``."""
    base, _, variant = label.partition("@")
    name = METHOD_NAMES.get(base, base)
    return f"{name} ({variant})" if variant else name


def mean_ci(values) -> tuple[float, float]:
    """The mean of ``values`` and the half-width of its 95% interval: 1.96 standard errors (the
    normal approximation; 0 for a single value)."""
    v = np.asarray(list(values), float)
    half = 1.96 * v.std(ddof=1) / np.sqrt(v.size) if v.size > 1 else 0.0
    return float(v.mean()), float(half)


def _stats(values: Sequence[float]) -> dict:
    v = np.asarray(values, float)
    if v.size == 0:
        return {"mean": None, "std": None, "ci95": None, "n": 0}
    mean, half = mean_ci(v)
    std = float(v.std(ddof=1)) if v.size > 1 else 0.0
    return {"mean": _r(mean), "std": _r(std), "ci95": _r(half), "n": int(v.size)}


def _r(x: float) -> float:
    return round(float(x), 6)


def _methods(records: Sequence[dict], order: Sequence[str]) -> list[str]:
    present = {r["method"] for r in records}
    return [m for m in order if m in present]


def _houses(records: Sequence[dict]) -> list[str]:
    return list(dict.fromkeys(r["house_ref"] for r in records))


def house_names(refs: Sequence[str]) -> dict[str, str]:
    """A distinct name per house reference: a file's stem, with as many of its folders as tell two
    files of one name apart (``a/h`` and ``b/h``); a generated house's reference is its name."""
    parts = {ref: Path(ref).with_suffix("").parts if ref.endswith(".json") else (ref,) for ref in refs}
    names = {}
    for ref, own in parts.items():
        others = [p for other, p in parts.items() if other != ref]
        depth = next((d for d in range(1, len(own) + 1) if all(p[-d:] != own[-d:] for p in others)),
                     None)
        names[ref] = ref if depth is None else "/".join(own[-depth:])
    return names


def summarize(records: Sequence[dict], methods: Sequence[str], num_targets: int) -> dict:
    """Per method: success rate, per-metric stats (total and per object index), the ratio of its
    mean to the Oracle's, and its reduction versus every other method ((other - it) / other)."""
    methods = _methods(records, methods)
    by_method = {m: [r for r in records if r["method"] == m] for m in methods}
    out: dict = {"num_targets": num_targets, "houses": _houses(records), "methods": {}}
    means = {}
    for m, rs in by_method.items():
        metrics = {k: _stats([r["total"][k] for r in rs]) for k in METRICS}
        per_object = {k: [_stats([r["targets"][i][k] for r in rs if i < len(r["targets"])])
                          for i in range(num_targets)] for k in METRICS}
        out["methods"][m] = {
            "episodes": len(rs),
            "success_rate": _r(np.mean([r["success"] for r in rs])) if rs else None,
            "targets_found": _r(np.mean([sum(t["found"] for t in r["targets"]) for r in rs])),
            "metrics": metrics,
            "per_object": per_object,
        }
        means[m] = {k: metrics[k]["mean"] for k in METRICS}
    for m in methods:
        entry = out["methods"][m]
        oracle = means.get("oracle")
        entry["ratio_to_oracle"] = (
            {k: _ratio(means[m][k], oracle[k]) for k in METRICS} if oracle else None)
        entry["reduction_vs"] = {
            other: {k: _reduction(means[m][k], means[other][k]) for k in METRICS}
            for other in methods if other != m}
    return out


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or b == 0:
        return None
    return _r(a / b)


def _reduction(mine: float | None, theirs: float | None) -> float | None:
    if mine is None or theirs is None or theirs == 0:
        return None
    return _r((theirs - mine) / theirs)


# -- table.md -----------------------------------------------------------------------------------


def _cell(values: Sequence[float]) -> str:
    if not values:
        return "-"
    v = np.asarray(values, float)
    if v.size == 1:  # one episode has no spread to show
        return f"{v[0]:.1f}"
    return f"{v.mean():.1f} ± {v.std(ddof=1):.1f}"


def table_markdown(records: Sequence[dict], methods: Sequence[str], num_targets: int) -> str:
    """Table I: per house x object index, mean ± std of each metric per method; then the
    aggregate over all houses with success rate and planning time."""
    methods = _methods(records, methods)
    houses = _houses(records)
    names = house_names(houses)
    lines: list[str] = []
    for start in range(0, len(houses), HOUSES_PER_TABLE):
        chunk = houses[start:start + HOUSES_PER_TABLE]
        trials = sorted({r["trial"] for r in records if r["house_ref"] in chunk})
        header = ["Metric", "Method"] + [f"{names[h]} object_{i + 1}" for h in chunk
                                         for i in range(num_targets)]
        lines += [f"Houses {start + 1}-{start + len(chunk)} of {len(houses)}, "
                  f"{len(trials)} {'trial' if len(trials) == 1 else 'trials'} each.", "",
                  "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for metric in METRICS:
            for m in methods:
                row = [METRIC_NAMES[metric], display_name(m)]
                for h in chunk:
                    rs = [r for r in records if r["house_ref"] == h and r["method"] == m]
                    row += [_cell([r["targets"][i][metric] for r in rs if i < len(r["targets"])])
                            for i in range(num_targets)]
                lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    lines += ["All houses: per episode (all targets), mean ± std (the mean alone for one episode).", "",
              "| Method | Episodes | Success | Collisions | Navigation steps | Detections | "
              "Planning time / decision (ms) | Wall time / episode (s) |",
              "|---|---|---|---|---|---|---|---|"]
    for m in methods:
        rs = [r for r in records if r["method"] == m]
        decisions = sum(r["decisions"] for r in rs)
        plan_ms = 1000 * sum(r["planning_time_s"] for r in rs) / decisions if decisions else 0.0
        lines.append("| " + " | ".join([
            display_name(m), str(len(rs)),
            f"{np.mean([r['success'] for r in rs]):.0%}",
            *[_cell([r["total"][k] for r in rs]) for k in METRICS],
            f"{plan_ms:.1f}", f"{np.mean([r['wall_time_s'] for r in rs]):.2f}"]) + " |")
    lines += ["", "Planning time / decision: the method's planning time over its decisions. Methods decide "
              "at different grains: Inter-POMDP makes a high-level decision at every step, while the "
              "Oracle, told where everything is, plans its whole tour in one long decision (an exact "
              "shortest tour over target orders, instances and viewpoints) and then only drives it."]
    return "\n".join(lines) + "\n"


# -- aggregate.png ------------------------------------------------------------------------------


def aggregate_figure(records: Sequence[dict], methods: Sequence[str], num_targets: int,
                     path: str | Path) -> Path:
    """Figure 3: one panel per metric, bars per object index (and all targets) and method, with
    one-std error bars, over every house and trial; and a panel of each method's success rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = _methods(records, methods)
    groups = [f"object_{i + 1}" for i in range(num_targets)] + ["all targets"]
    fig, axes = plt.subplots(1, len(METRICS) + 1, figsize=(4.2 * len(METRICS) + 2.6, 4.2),
                             gridspec_kw={"width_ratios": [1.0] * len(METRICS) + [0.55]})
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(groups))
    colors = plt.get_cmap("tab10")
    for ax, metric in zip(axes, METRICS, strict=False):
        for j, m in enumerate(methods):
            rs = [r for r in records if r["method"] == m]
            cols = [[r["targets"][i][metric] for r in rs if i < len(r["targets"])]
                    for i in range(num_targets)] + [[r["total"][metric] for r in rs]]
            mean = [np.mean(c) if c else 0.0 for c in cols]
            std = [np.std(c, ddof=1) if len(c) > 1 else 0.0 for c in cols]
            below = np.minimum(std, mean)  # counts are never negative
            ax.bar(x + (j - (len(methods) - 1) / 2) * width, mean, width, yerr=[below, std],
                   capsize=2, label=display_name(m), color=colors(j))
        ax.set_title(f"{METRIC_NAMES[metric]} per mission")
        ax.set_xticks(x, groups, fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    success = axes[-1]
    for j, m in enumerate(methods):
        outcomes = [bool(r["success"]) for r in records if r["method"] == m]
        rate, lo, hi = _wilson(sum(outcomes), len(outcomes))
        err = [[100 * max(rate - lo, 0.0)], [100 * max(hi - rate, 0.0)]]  # rounding: never < 0
        success.bar(j, 100 * rate, 0.7, yerr=err, capsize=3, color=colors(j))
        inside = rate >= 0.3  # upright inside its bar where it fits, else above the error bar
        success.text(j, 3 if inside else 100 * hi + 2, f"{100 * rate:.0f}%", ha="center",
                     va="bottom", rotation=90, fontsize=7, weight="bold",
                     color="white" if inside else "black")
    success.set_title("Success rate (%)")
    success.set_ylim(0, 115)
    success.set_xticks(range(len(methods)), [display_name(m) for m in methods], fontsize=7,
                       rotation=30, ha="right")
    success.grid(axis="y", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", ncol=min(len(methods), 6), fontsize=8, frameon=False)
    n_houses = len(_houses(records))
    fig.suptitle(f"{n_houses} house(s), {len(records) // max(len(methods), 1)} episodes per method",
                 fontsize=10, x=0.01, ha="left")
    fig.text(0.01, 0.01,
             "object_k: the k-th target in the order found, counted since the previous target was "
             "found (the first target not found takes what the mission spent after the last find). "
             "Bars: mean over episodes, failed ones included; error bars: one standard deviation. "
             "Success: every target detected before Declare; error bars: 95% Wilson interval.",
             fontsize=7, color="#444444", wrap=True)
    fig.tight_layout(rect=(0, 0.06, 1, 0.93))
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float, float]:
    """The success rate and its Wilson score interval."""
    if n == 0:
        return 0.0, 0.0, 0.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return p, max(0.0, centre - half), min(1.0, centre + half)


def write_outputs(records: Sequence[dict], config, out: str | Path) -> None:
    """``summary.json``, ``table.md`` and ``aggregate.png`` of a bench's records into ``out``."""
    out = Path(out)
    methods, n = config.methods, config.num_targets
    summary = summarize(records, methods, n)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    (out / "table.md").write_text(table_markdown(records, methods, n))
    if records:
        aggregate_figure(records, methods, n, out / "aggregate.png")
