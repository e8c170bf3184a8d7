"""Episode traces (``run --trace``) and their replay page (``replay --html``), checked in a real
headless Chromium when one is installed (CI installs Debian's ``chromium``)."""

from __future__ import annotations

import io
import json
import os
import re

import numpy as np
import pytest
from PIL import Image

from browser import Chromium, find_chromium
from interpomdp.cli import main
from interpomdp.errors import ConfigError
from interpomdp.eval.runner import run_episode
from interpomdp.eval.trace import read_trace, unpack
from interpomdp.world.houses import load_grid


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    out = tmp_path_factory.mktemp("trace") / "episode.jsonl"
    outcome = run_episode(load_grid(), "inter-pomdp", 0, trace=out)
    return outcome, read_trace(out), out


@pytest.fixture(scope="module")
def page(traced, tmp_path_factory):
    _, _, trace_file = traced
    out = tmp_path_factory.mktemp("replay") / "replay.html"
    assert main(["replay", str(trace_file), "--html", str(out)]) == 0
    return out


def test_the_trace_records_every_action_and_each_high_level_decision(traced):
    outcome, trace, _ = traced
    sim, head = outcome.simulator, trace["header"]
    steps = [e for e in trace["events"] if e["kind"] == "step"]
    decisions = [e for e in trace["events"] if e["kind"] == "decision"]
    total = outcome.result["total"]
    assert len(steps) == total["nav_steps"] + total["detections"] + 1  # and the Declare
    assert steps[-1]["action"] == "declare" and steps[-1]["success"] is outcome.result["success"]
    assert sum(s.get("collided", False) for s in steps) == total["collisions"]
    motion = [s["pose"] for s in steps if s["action"] not in ("sense", "declare")]
    assert [head["start"], *motion] == [[p.row, p.col, p.heading] for p in sim.trajectory]
    found = [t for s in steps if s["action"] == "sense" for t in s["newly_found"]]
    assert found == [t["type"] for t in outcome.result["targets"] if t["found"]]
    assert len(decisions) == len(outcome.agent.stats.latencies["high"])
    assert all(d["missing"] for d in decisions)  # a decision is taken while a target is missing
    first = unpack(decisions[0]["belief"]["u8"], tuple(head["shape"]))
    assert first.max() == 255 and (first > 0).sum() > 20  # spread over the search locations
    assert trace["result"] == outcome.result
    shape = tuple(head["shape"])
    layers = unpack(head["layers"], shape)
    assert (layers == head["kinds"]["wall"]).any() and (layers == head["kinds"]["furniture"]).any()
    for s in steps:
        if s["action"] == "sense":
            assert all(0 <= i < shape[0] * shape[1] for i in s["seen"])


def test_run_trace_from_the_command_line_and_a_method_without_a_belief(tmp_path, capsys):
    out = tmp_path / "oracle.jsonl"
    assert main(["run", "--method", "oracle", "--trace", str(out)]) == 0
    assert f"trace: {out}" in capsys.readouterr().out
    trace = read_trace(out)
    decisions = [e for e in trace["events"] if e["kind"] == "decision"]
    assert decisions and all("belief" not in d for d in decisions)  # the Oracle keeps none


def test_the_replay_page_is_one_self_contained_file(page, traced):
    html = page.read_text()
    assert "/*TRACE*/" not in html
    # nothing fetched: no external scripts, styles, images or links
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert "<script src" not in html and "<link" not in html
    data = html.split('<script id="trace-data" type="application/json">', 1)[1].split("</script>", 1)[0]
    assert json.loads(data)["result"] == traced[0].result


def test_a_file_that_is_no_trace_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"method": "x"}\n')
    with pytest.raises(ConfigError, match="not a trace record"):
        read_trace(bad)
    bad.write_text('{"kind": "step"}\n')
    assert main(["replay", str(bad)]) == 1
    assert "run --trace" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="cannot read"):
        read_trace(tmp_path / "missing.jsonl")


CHROMIUM = find_chromium()


def test_ci_has_a_browser():
    """CI (``.ci/run``) installs Chromium and sets INTERPOMDP_REQUIRE_BROWSER, so there the browser
    test below cannot silently skip."""
    if os.environ.get("INTERPOMDP_REQUIRE_BROWSER") and CHROMIUM is None:
        pytest.fail("INTERPOMDP_REQUIRE_BROWSER is set but no chromium is on PATH")


def _canvas_stats(browser) -> dict:
    """Counts of the canvas's pixels: not background, path red, belief heat."""
    return browser.evaluate("""(() => {
        const c = document.getElementById('map');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let painted = 0, red = 0, colours = new Set();
        for (let i = 0; i < d.length; i += 4) {
            const [r, g, b] = [d[i], d[i + 1], d[i + 2]];
            if (r < 250 || g < 250 || b < 250) painted++;
            if (r === 224 && g === 16 && b === 16) red++;
            if (i % 64 === 0) colours.add((r << 16) | (g << 8) | b);
        }
        return {painted, red, colours: colours.size, total: d.length / 4};
    })()""")


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (CI installs Debian's chromium); "
                                             "the browser test of the replay page is skipped")
def test_the_replay_page_plays_in_a_headless_chromium(page, traced):
    outcome, trace, _ = traced
    n = sum(e["kind"] == "step" for e in trace["events"])
    with Chromium(CHROMIUM) as browser:
        browser.open(page)
        assert browser.evaluate("document.body.dataset.step") == "0"
        # the step count of every picture: navigation steps and Senses, the closing Declare not counted
        total = outcome.result["total"]
        assert browser.evaluate("document.getElementById('steptotal').textContent") == \
            str(total["nav_steps"] + total["detections"])
        assert "inter-pomdp on" in browser.evaluate("document.getElementById('title').textContent")
        assert browser.evaluate("document.querySelectorAll('#legend li').length") >= 13
        assert browser.evaluate("document.querySelectorAll('#metrics tbody tr').length") == 3
        start = _canvas_stats(browser)
        assert start["painted"] > 0.5 * start["total"] and start["colours"] > 8  # the map is drawn

        for _ in range(5):
            browser.evaluate("document.getElementById('forward').click()")
        assert browser.evaluate("document.body.dataset.step") == "5"
        assert browser.evaluate("document.getElementById('event').textContent").startswith("step 5:")
        browser.evaluate("""(() => { const s = document.getElementById('slider');
                             s.value = 120; s.dispatchEvent(new Event('input')); })()""")
        assert browser.evaluate("document.getElementById('stepnum').textContent") == "120"
        middle = _canvas_stats(browser)
        assert middle["red"] > start["red"]  # the trajectory so far grew
        assert "decision" in browser.evaluate("document.getElementById('beliefinfo').textContent")

        browser.evaluate("document.getElementById('play').click()")
        assert browser.evaluate("document.body.dataset.playing") == "true"
        browser.evaluate("new Promise(r => setTimeout(r, 700))")
        browser.evaluate("document.getElementById('play').click()")  # pause
        assert browser.evaluate("document.body.dataset.playing") == "false"
        played = int(browser.evaluate("document.body.dataset.step"))
        assert 120 < played <= n

        browser.evaluate("document.getElementById('last').click()")
        assert browser.evaluate("document.body.dataset.step") == str(n)
        found = [t["type"] for t in outcome.result["targets"] if t["found"]]
        assert browser.evaluate("document.body.dataset.found").split(",") == found
        totals = browser.evaluate(
            "[...document.querySelectorAll('#metrics tfoot td')].map(td => td.textContent)")
        assert totals[2:] == [str(total["nav_steps"]), str(total["collisions"]), str(total["detections"])]
        shot = np.asarray(Image.open(io.BytesIO(browser.screenshot())).convert("RGB"))
        assert shot.std() > 20 and len(np.unique(shot.reshape(-1, 3), axis=0)) > 50


def test_bench_writes_the_trace_of_every_episode_it_runs(tmp_path):
    from interpomdp.eval.bench import BenchConfig, run_bench

    config = BenchConfig(trials=1, methods=("greedy", "oracle"), trace_dir=str(tmp_path / "traces"))
    result = run_bench(["generated-12"], config, tmp_path / "bench")
    assert not result.failed
    for method in ("greedy", "oracle"):
        trace = read_trace(tmp_path / "traces" / f"generated-12_trial0_{method}.jsonl")
        record = next(r for r in result.records if r["method"] == method)
        assert trace["header"]["house"] == record["house"] == "generated-12"
        assert trace["result"]["total"] == record["total"]
