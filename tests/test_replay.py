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
@pytest.mark.slow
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


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (CI installs Debian's chromium); "
                                             "the browser test of the replay page is skipped")
@pytest.mark.slow
def test_the_replay_page_counts_cos_pomdps_dones_as_its_detections(tmp_path):
    from interpomdp.eval.runner import RunConfig
    from interpomdp.knowledge.correlations import CorrelationModel
    from interpomdp.sim.simulator import SimConfig

    trace_file, out = tmp_path / "cos.jsonl", tmp_path / "cos.html"
    config = RunConfig(sim=SimConfig(step_limit=400),
                       agent_options={"correlations": CorrelationModel({}, {}), "num_sims": 40})
    outcome = run_episode(load_grid(), "cos-pomdp", 0, config=config, trace=trace_file)
    total = outcome.result["total"]
    steps = [e for e in read_trace(trace_file)["events"] if e["kind"] == "step"]
    dones = [s for s in steps if s["action"] == "declare_found"]
    assert dones and len(dones) == total["detections"]  # a Done is its detection, as the bench counts
    assert main(["replay", str(trace_file), "--html", str(out)]) == 0
    with Chromium(CHROMIUM) as browser:
        browser.open(out)
        browser.evaluate("document.getElementById('last').click()")
        totals = browser.evaluate(
            "[...document.querySelectorAll('#metrics tfoot td')].map(td => td.textContent)")
        assert totals[2:] == [str(total["nav_steps"]), str(total["collisions"]), str(total["detections"])]
        found = [t["type"] for t in outcome.result["targets"] if t["found"]]
        assert browser.evaluate("document.body.dataset.found").split(",") == found
        done = steps.index(dones[0]) + 1
        browser.evaluate(f"""(() => {{ const s = document.getElementById('slider');
                             s.value = {done}; s.dispatchEvent(new Event('input')); }})()""")
        assert ": Done, " in browser.evaluate("document.getElementById('event').textContent")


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


# -- a trace or house that attacks the page ------------------------------------------------------------

PWN = "document.body.dataset.pwned=1"
PAYLOADS = (f'<img src=x onerror="{PWN}">', f'<details open ontoggle="{PWN}">x</details>',
            f'<svg><animate onbegin="{PWN}" attributeName="x" dur="1s"/></svg>', "<!--<script>",
            f"</script><script>{PWN}</script>", "a\u2028b&amp;")
DRAWN_SVGS = 17  # the legend's icons: 13 marks and 4 room floors


def _hostile(trace: dict) -> dict:
    """``trace`` with its strings replaced by markup: target types (everywhere they appear), room ids
    and types, furniture ids and types, the house and the method."""
    trace = json.loads(json.dumps(trace))
    head = trace["header"]
    renamed = {t["type"]: f"{PAYLOADS[i % len(PAYLOADS)]}{i}" for i, t in enumerate(head["targets"])}
    for t in head["targets"]:
        t["type"] = renamed[t["type"]]
    for e in trace["events"]:
        for key in ("newly_found", "targets", "missing"):
            if key in e:
                e[key] = [renamed.get(t, t) for t in e[key]]
    for i, item in enumerate(head["rooms"] + head["furniture"]):
        item["id"] = PAYLOADS[i % len(PAYLOADS)]
        item["type"] = PAYLOADS[(i + 1) % len(PAYLOADS)]
    head["house"], head["method"] = PAYLOADS[3] + PAYLOADS[0], PAYLOADS[2]
    return trace


def _write_trace(trace: dict, path) -> None:
    lines = [trace["header"], *trace["events"]]
    if trace["result"] is not None:
        lines.append({"kind": "result", "result": trace["result"]})
    path.write_text("".join(json.dumps(r) + "\n" for r in lines), encoding="utf-8")


def test_the_page_embeds_no_markup_and_runs_only_its_own_script(traced, tmp_path):
    from interpomdp.viz.replay import replay_html

    html = replay_html(_hostile(traced[1]))
    data = html.split('<script id="trace-data" type="application/json">', 1)[1].split("</script>", 1)[0]
    assert not set("<>&\u2028\u2029") & set(data)
    assert json.loads(data) == _hostile(traced[1])  # the same strings, escaped as JSON
    policy = re.search(r'http-equiv="Content-Security-Policy" content="([^"]+)"', html).group(1)
    assert "unsafe-inline" not in policy and "script-src 'sha256-" in policy
    assert "innerHTML" not in html and "insertAdjacentHTML" not in html


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (CI installs Debian's chromium)")
def test_markup_in_a_trace_runs_nothing_and_the_page_still_draws(traced, tmp_path):
    trace = _hostile(traced[1])
    hostile, out = tmp_path / "hostile.jsonl", tmp_path / "hostile.html"
    _write_trace(trace, hostile)
    assert main(["replay", str(hostile), "--html", str(out)]) == 0
    with Chromium(CHROMIUM) as browser:
        browser.open(out)
        browser.evaluate("document.getElementById('last').click()")
        browser.evaluate("new Promise(r => setTimeout(r, 300))")  # time for onbegin / ontoggle
        assert browser.evaluate("document.body.dataset.pwned") is None
        assert browser.evaluate("document.querySelectorAll('img, details, animate, script').length") == 2
        assert browser.evaluate("document.querySelectorAll('svg').length") == DRAWN_SVGS
        assert browser.evaluate("[...document.querySelectorAll('*')].some(e => [...e.attributes]"
                                ".some(a => a.name.startsWith('on')))") is False
        assert browser.evaluate("document.getElementById('title').textContent").startswith(
            trace["header"]["method"] + " on " + trace["header"]["house"])
        types = browser.evaluate("[...document.querySelectorAll('#metrics tbody tr')]"
                                 ".map(tr => tr.cells[0].textContent)")
        assert sorted(types) == sorted(t["type"] for t in trace["header"]["targets"])
        assert browser.evaluate("document.body.dataset.step") == str(
            sum(e["kind"] == "step" for e in trace["events"]))
        drawn = _canvas_stats(browser)
        assert drawn["painted"] > 0.5 * drawn["total"] and drawn["colours"] > 8


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (CI installs Debian's chromium)")
def test_markup_in_a_house_file_its_name_and_its_ids_runs_nothing(tmp_path):
    from house_fixtures import two_room_house

    text = json.dumps(two_room_house())
    for old, new in (("room|1", PAYLOADS[3]), ("room|2", PAYLOADS[0]), ("SideTable|2|0", PAYLOADS[1]),
                     ("Apple|2|0|0", PAYLOADS[2])):
        text = text.replace(json.dumps(old), json.dumps(new))
    house = tmp_path / f"{PAYLOADS[3]}{PAYLOADS[0]}.json"
    house.write_text(text, encoding="utf-8")
    trace, out = tmp_path / "t.jsonl", tmp_path / "t.html"
    assert main(["run", "--house", str(house), "--method", "oracle", "--targets", "Apple",
                 "--trace", str(trace)]) == 0
    assert main(["replay", str(trace), "--html", str(out)]) == 0
    with Chromium(CHROMIUM) as browser:
        browser.open(out)
        browser.evaluate("document.getElementById('last').click()")
        browser.evaluate("new Promise(r => setTimeout(r, 300))")
        assert browser.evaluate("document.body.dataset.pwned") is None
        assert browser.evaluate("document.querySelectorAll('img, details, animate, script').length") == 2
        assert house.stem in browser.evaluate("document.getElementById('title').textContent")
        assert browser.evaluate("document.body.dataset.found") == "Apple"
        assert _canvas_stats(browser)["colours"] > 4


def _header_set(key, value):
    def mutate(trace):
        trace["header"][key] = value
    return mutate


BROKEN_TRACES = {
    "no shape": (lambda t: t["header"].pop("shape"), "missing field 'shape'"),
    "text shape": (_header_set("shape", "40x40"), "header.shape: expected list"),
    "huge shape": (_header_set("shape", [100000, 100000]), "not a grid of 1 to"),
    "room not base64": (_header_set("room", "not base64!"), "header.room: not base64"),
    "room of the wrong size": (_header_set("room", "AAAA"), "header.room: 3 cells"),
    "no targets": (lambda t: t["header"].pop("targets"), "missing field 'targets'"),
    "a room the header does not list": (lambda t: t["header"].__setitem__("rooms", t["header"]["rooms"][:1]),
                                        "the header lists 1 rooms"),
    "no house": (lambda t: t["header"].pop("house"), "missing field 'house'"),
    "no method": (lambda t: t["header"].pop("method"), "missing field 'method'"),
    "start off the grid": (_header_set("start", [-1, 0, 0]), "header.start: [-1, 0, 0] lies outside"),
    "a pose off the grid": (lambda t: t["events"][-1].__setitem__("pose", [0, 10**6, 0]), "pose"),
    "an unknown found target": (lambda t: next(e for e in t["events"] if e.get("newly_found"))
                                ["newly_found"].append("Nothing"), "names no target"),
}


@pytest.mark.parametrize("case", list(BROKEN_TRACES))
def test_a_broken_trace_is_one_line_naming_the_problem(case, traced, tmp_path, capsys):
    trace = json.loads(json.dumps(traced[1]))
    mutate, message = BROKEN_TRACES[case]
    mutate(trace)
    bad, out = tmp_path / "bad.jsonl", tmp_path / "bad.html"
    _write_trace(trace, bad)
    assert main(["replay", str(bad), "--html", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and str(bad) in err and "\n" not in err and len(err) < 300
    assert not out.exists()


RAW_TRACES = {
    "NaN": (b'{"kind": "header", "format": 1, "cell_m": NaN}\n', "NaN is not a number"),
    "infinite": (b'{"kind": "header", "format": 1, "cell_m": 1e999}\n', "out of range"),
    "not UTF-8": (b'{"kind": "header", "house": "\xff\xfe"}\n', "not a text (UTF-8) file"),
    "deep nesting": (b'{"kind": "header", "x": ' + b"[" * 100_000 + b"]" * 100_000 + b"}\n",
                     "nested too deeply"),
    "5000 digits": (b'{"kind": "header", "format": ' + b"9" * 5000 + b"}\n", "not a usable JSON line"),
    "a list": (b"[1, 2]\n", "not a trace record"),
}


@pytest.mark.parametrize("case", list(RAW_TRACES))
def test_an_unreadable_trace_is_one_line_naming_the_problem(case, tmp_path, capsys):
    text, message = RAW_TRACES[case]
    bad = tmp_path / "bad.jsonl"
    bad.write_bytes(text)
    assert main(["replay", str(bad), "--html", str(tmp_path / "bad.html")]) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and len(err) < 300
