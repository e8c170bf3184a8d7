"""``interpomdp bench``: outputs, resume after an interruption, and Dask workers that die."""

from __future__ import annotations

import fcntl
import json
import logging
import shutil
from collections import Counter
from pathlib import Path

import pytest

from house_fixtures import HOUSES_DIR
from interpomdp.cli import main
from interpomdp.errors import ConfigError
from interpomdp.eval.bench import BenchConfig, house_refs, parse_rooms, run_bench

SMALL = HOUSES_DIR / "zgao_houses_20_house_1.json"

pytestmark = pytest.mark.skipif(not SMALL.exists(), reason=f"{HOUSES_DIR} not found")

ARGS = ["--houses", str(SMALL), "--trials", "2", "--methods", "oracle,random,greedy",
        "--step-limit", "300", "--no-progress"]


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "full"
    assert main(["bench", *ARGS, "--out", str(out)]) == 0
    return out


def test_outputs_hold_every_episode_and_the_table_layout(full_run):
    lines = (full_run / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 2 * 3
    keys = {(json.loads(x)["trial"], json.loads(x)["method"]) for x in lines}
    assert keys == {(t, m) for t in range(2) for m in ("oracle", "random", "greedy")}
    table = (full_run / "table.md").read_text()
    assert "object_1" in table and "object_3" in table
    for row in ("Collision Counts | Oracle", "Navigation Steps | Random",
                "Detection Counts | Greedy"):
        assert row in table
    assert (full_run / "aggregate.png").read_bytes()[:4] == b"\x89PNG"


def test_summary_ratios_and_reductions_are_consistent(full_run):
    summary = json.loads((full_run / "summary.json").read_text())
    methods = summary["methods"]
    assert set(methods) == {"oracle", "random", "greedy"}
    oracle = methods["oracle"]
    assert oracle["success_rate"] == 1.0 and oracle["metrics"]["collisions"]["mean"] == 0
    assert oracle["ratio_to_oracle"]["nav_steps"] == 1.0
    rnd = methods["random"]
    steps = rnd["metrics"]["nav_steps"]["mean"]
    assert rnd["ratio_to_oracle"]["nav_steps"] == pytest.approx(
        steps / oracle["metrics"]["nav_steps"]["mean"], rel=1e-5)
    assert rnd["ratio_to_oracle"]["nav_steps"] >= 1.0  # the oracle is the lower bound
    assert oracle["reduction_vs"]["random"]["nav_steps"] == pytest.approx(
        1 - oracle["metrics"]["nav_steps"]["mean"] / steps, rel=1e-5)
    assert oracle["ratio_to_oracle"]["collisions"] is None  # 0 / 0 has no ratio


def test_interrupted_then_resumed_bench_gives_the_same_summary(full_run, tmp_path):
    out = tmp_path / "resumed"
    out.mkdir()
    lines = (full_run / "episodes.jsonl").read_text().splitlines(keepends=True)
    # killed after two episodes, in the middle of writing the third
    (out / "episodes.jsonl").write_text("".join(lines[:2]) + lines[2][:25])
    shutil.copy(full_run / "bench.json", out / "bench.json")
    assert main(["bench", *ARGS, "--out", str(out), "--resume"]) == 0
    assert (out / "summary.json").read_text() == (full_run / "summary.json").read_text()
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 6


def test_rerun_without_resume_refuses_to_mix_benches(full_run, tmp_path, capsys):
    out = tmp_path / "again"
    shutil.copytree(full_run, out)
    assert main(["bench", *ARGS, "--out", str(out)]) == 1
    assert "--resume" in capsys.readouterr().err


def test_resume_with_other_settings_is_refused(full_run, tmp_path, capsys):
    out = tmp_path / "other"
    shutil.copytree(full_run, out)
    args = [a if a != "300" else "400" for a in ARGS]
    assert main(["bench", *args, "--out", str(out), "--resume"]) == 1
    assert "step_limit" in capsys.readouterr().err


def test_bad_options_name_the_problem():
    with pytest.raises(ConfigError, match="MIN-MAX"):
        parse_rooms("8to12")
    with pytest.raises(ConfigError, match="no such house"):
        house_refs(["/nonexistent/house.json"])
    with pytest.raises(ConfigError, match="unknown method 'nope'"):
        BenchConfig(methods=("oracle", "nope"))
    assert house_refs(generate=2, rooms=(8, 9)) == ["generated-10000:8-9", "generated-10001:8-9"]
    assert house_refs(generate=2, first_seed=40000) == ["generated-40000", "generated-40001"]
    with pytest.raises(ConfigError, match="--house-seed"):
        house_refs(generate=2, first_seed=-1)


@pytest.mark.slow
def test_dask_worker_that_dies_loses_only_its_running_episode(full_run, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    faults = tmp_path / "faults"
    faults.mkdir()
    tests_dir = str(Path(__file__).resolve().parent)
    monkeypatch.setenv("PYTHONPATH", tests_dir)
    monkeypatch.setenv("BENCH_FAULTS_DIR", str(faults))
    monkeypatch.syspath_prepend(tests_dir)
    import bench_faults

    config = BenchConfig(trials=2, methods=("oracle", "random", "greedy"), step_limit=300)
    out = tmp_path / "dask"
    result = run_bench([str(SMALL)], config, out, workers=2, fn=bench_faults.die_once)
    assert (faults / "died").exists()
    assert not result.failed and result.ran == 6
    calls = Counter((faults / "calls.log").read_text().splitlines())
    assert calls[f"{SMALL}|0|random"] == 2  # the episode that was running is run again ...
    assert all(n == 1 for key, n in calls.items() if key != f"{SMALL}|0|random")  # ... no other
    assert (out / "summary.json").read_text() == (full_run / "summary.json").read_text()


def test_agent_options_reach_the_agent_and_bad_ones_are_refused(tmp_path, capsys):
    from interpomdp.commands.bench import parse_agent_options

    assert parse_agent_options(["cos-pomdp.num_sims=20", "csg-tl.model_path=a.pt"],
                               ("cos-pomdp", "csg-tl")) == {
        "cos-pomdp": {"num_sims": 20}, "csg-tl": {"model_path": "a.pt"}}
    with pytest.raises(ConfigError, match="no option 'sims'"):
        BenchConfig(methods=("cos-pomdp",), agent_options={"cos-pomdp": {"sims": 1}})
    out = tmp_path / "opts"
    assert main(["bench", "--houses", str(SMALL), "--trials", "1", "--methods", "greedy",
                 "--agent-option", "greedy.relations=commonsense", "--step-limit", "100",
                 "--no-progress", "--out", str(out)]) == 0
    assert json.loads((out / "bench.json").read_text())["agent_options"] == {
        "greedy": {"relations": "commonsense"}}
    assert main(["bench", "--houses", str(SMALL), "--methods", "greedy", "--agent-option",
                 "oracle.x=1", "--out", str(out), "--resume"]) == 1
    assert "not in --methods" in capsys.readouterr().err


@pytest.mark.slow
def test_a_variant_label_runs_its_method_with_its_own_options(tmp_path):
    config = BenchConfig(trials=1, step_limit=120, methods=("greedy", "greedy@all-likely"),
                         agent_options={"greedy@all-likely": {"relations": "commonsense"}})
    result = run_bench([str(SMALL)], config, tmp_path / "variants")
    assert [r["method"] for r in result.records] == ["greedy", "greedy@all-likely"]
    table = (tmp_path / "variants" / "table.md").read_text()
    assert "Greedy (all-likely)" in table
    with pytest.raises(ConfigError, match="NAME@LABEL"):
        BenchConfig(methods=("nope@x",))


@pytest.mark.slow
def test_scheduler_address_runs_the_bench_on_that_cluster(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    config = BenchConfig(trials=1, methods=("oracle", "greedy"), step_limit=200)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        result = run_bench([str(SMALL)], config, tmp_path / "remote",
                           scheduler=cluster.scheduler_address)
        with distributed.Client(cluster) as client:
            assert client.run(lambda: 1)  # the cluster is still up: the bench only disconnected
    assert result.ran == 2 and not result.failed
    monkeypatch.setattr("interpomdp.eval.executors.CONNECT_TIMEOUT", 1.0)
    with pytest.raises(ConfigError, match="cannot reach the Dask scheduler"):
        run_bench([str(SMALL)], config, tmp_path / "nowhere", scheduler="tcp://127.0.0.1:9")


def test_resume_sets_aside_bad_lines_with_their_numbers(full_run, tmp_path, caplog):
    out = tmp_path / "damaged"
    out.mkdir()
    lines = (full_run / "episodes.jsonl").read_text().splitlines(keepends=True)
    wrong_trial = json.dumps({**json.loads(lines[3]), "trial": "three"}) + "\n"
    damaged = [lines[0], "garbage {\n", lines[1], "{}\n", "[1, 2]\n", wrong_trial, lines[0],
               lines[2], lines[3][:40]]  # ... and the last line torn mid-write
    (out / "episodes.jsonl").write_text("".join(damaged))
    shutil.copy(full_run / "bench.json", out / "bench.json")
    with caplog.at_level(logging.WARNING, logger="interpomdp"):
        assert main(["bench", *ARGS, "--out", str(out), "--resume"]) == 0
    assert (out / "summary.json").read_text() == (full_run / "summary.json").read_text()
    kept = (out / "episodes.jsonl").read_text().splitlines()
    assert len(kept) == 6 and len({(json.loads(x)["trial"], json.loads(x)["method"])
                                   for x in kept}) == 6
    rejected = [json.loads(x) for x in (out / "episodes.rejected.jsonl").read_text().splitlines()]
    assert [r["line"] for r in rejected] == [2, 4, 5, 6, 7]
    assert rejected[4]["problem"] == "repeats the episode of line 1"
    assert rejected[1]["text"] == "{}" and "trial" in rejected[3]["problem"]
    assert "line 2: not a JSON object" in caplog.text and "torn last line" in caplog.text
    assert main(["bench", *ARGS, "--out", str(out), "--resume"]) == 0  # resumable again


@pytest.mark.parametrize("content", ["{not json", "[1, 2]", "\x00\xff"])
def test_resume_with_a_corrupt_bench_json_is_a_one_line_error(full_run, tmp_path, capsys, content):
    out = tmp_path / "corrupt"
    shutil.copytree(full_run, out)
    (out / "bench.json").write_text(content)
    assert main(["bench", *ARGS, "--out", str(out), "--resume"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bench.json: not a bench settings file" in err


def test_a_second_bench_on_a_locked_folder_stops_at_once(tmp_path, capsys):
    out = tmp_path / "locked"
    out.mkdir()
    with (out / ".lock").open("a+") as held:  # a bench running in another process
        fcntl.flock(held, fcntl.LOCK_EX)
        held.write("4242")
        held.flush()
        assert main(["bench", *ARGS, "--out", str(out)]) == 1
    assert "another bench is writing to this folder (pid 4242)" in capsys.readouterr().err
    assert not (out / "episodes.jsonl").exists()


def test_out_that_is_a_file_or_under_a_file_is_refused(tmp_path, capsys):
    afile = tmp_path / "results.txt"
    afile.write_text("keep me")
    for out in (afile, afile / "sub"):
        assert main(["bench", *ARGS, "--out", str(out)]) == 1
        assert "--out" in capsys.readouterr().err
    assert afile.read_text() == "keep me"


@pytest.mark.parametrize("extra, message", [
    (["--num-targets", "50"], "50"),
    (["--agent-option", "greedy.near_share=\"abc\""], "option 'near_share'"),
    (["--agent-option", "cos-pomdp.num_sims=\"abc\""], "option 'num_sims'"),
])
def test_bad_bench_settings_stop_before_the_first_episode(tmp_path, capsys, extra, message):
    out = tmp_path / "bad"
    args = ["--houses", str(SMALL), "--trials", "2", "--methods", "greedy,cos-pomdp",
            "--no-progress", "--out", str(out), *extra]
    assert main(["bench", *args]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (out / "episodes.jsonl").exists() and not (out / "summary.json").exists()


def test_a_corrupt_house_stops_the_bench_before_the_first_episode(tmp_path, capsys):
    bad = tmp_path / "broken.json"
    bad.write_text(SMALL.read_text()[:5000])
    out = tmp_path / "out"
    assert main(["bench", "--houses", str(SMALL), str(bad), "--methods", "greedy",
                 "--no-progress", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "broken.json: not valid JSON" in err
    assert not (out / "episodes.jsonl").exists()


@pytest.mark.slow
def test_local_dask_cluster_listens_on_loopback_only():
    pytest.importorskip("distributed")
    psutil = pytest.importorskip("psutil")
    from interpomdp.eval.executors import dask_client

    with dask_client(workers=2) as client:
        assert client.run(lambda: 1)
        me = psutil.Process()
        listening = [c.laddr for p in (me, *me.children(recursive=True))
                     for c in p.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN]
    assert len(listening) >= 3  # the scheduler, two workers (and their nannies)
    assert all(addr.ip.startswith("127.") for addr in listening), listening


def test_a_dashboard_asked_for_without_bokeh_is_a_warning_not_a_listener(caplog):
    pytest.importorskip("distributed")
    psutil = pytest.importorskip("psutil")
    import importlib.util

    if importlib.util.find_spec("bokeh") is not None:
        pytest.skip("bokeh is installed: the dashboard would open as asked")
    from interpomdp.eval.executors import dask_client

    links = []
    with caplog.at_level(logging.WARNING, logger="interpomdp"), \
            dask_client(workers=1, dashboard="0.0.0.0:0", on_dashboard=links.append) as client:
        assert client.run(lambda: 1)
        me = psutil.Process()
        listening = [c.laddr for p in (me, *me.children(recursive=True))
                     for c in p.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN]
    assert "needs the 'bokeh' package" in caplog.text and links == []
    assert all(addr.ip.startswith("127.") for addr in listening), listening


# -- hostile schedulers, absurd sizes, colliding names, unusable folders ---------------------------


class _Listener:
    """A TCP listener on loopback that answers each connection with ``reply`` (never, when None),
    reading what the client sends first when ``read_first`` (an HTTP server waits for a request)."""

    def __init__(self, reply: bytes | None = None, read_first: bool = False):
        import socket
        import threading

        self.socket = socket.create_server(("127.0.0.1", 0))
        self.port = self.socket.getsockname()[1]
        self.held: list = []

        def serve() -> None:
            while True:
                try:
                    conn, _ = self.socket.accept()
                except OSError:
                    return
                self.held.append(conn)
                try:
                    if read_first:
                        conn.recv(4096)
                    if reply is not None:
                        conn.sendall(reply)
                except OSError:
                    pass

        threading.Thread(target=serve, daemon=True).start()

    def close(self) -> None:
        for conn in self.held:
            conn.close()
        self.socket.close()


HTTP_REPLY = b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"


def _bench_on_scheduler(port: int, tmp_path, capsys) -> str:
    """The bench's stderr against a --scheduler on this loopback port, checked to be one line that
    came within the connect timeout (set to 1 s)."""
    import time

    t0 = time.monotonic()
    assert main(["bench", *ARGS, "--out", str(tmp_path / "out"), "--scheduler",
                 f"tcp://127.0.0.1:{port}"]) == 1
    elapsed = time.monotonic() - t0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot reach the Dask scheduler" in err, err
    # the bench's own start (houses, imports) comes on top of the timeout, slower on a loaded machine;
    # the fault was a hang of minutes
    assert elapsed < 1.0 + 14.0, f"{elapsed:.1f} s for a 1 s connect timeout"
    return err


@pytest.mark.parametrize("reply, read_first, message", [
    (None, False, "no Dask handshake within 1 s"),  # accepts, never answers
    (HTTP_REPLY, True, "its answer is not Dask's"),  # an HTTP server's error reply
    (b"\x00\x01\x02\x03" * 8 + b"garbage" * 50, False, "its answer is not Dask's"),
    (b"\xff" * 64, False, "its answer is not Dask's"),
], ids=["silent", "http-error", "garbage", "ones"])
def test_a_scheduler_that_is_not_dask_is_one_line_within_the_connect_timeout(
        tmp_path, capsys, monkeypatch, reply, read_first, message):
    monkeypatch.setattr("interpomdp.eval.executors.CONNECT_TIMEOUT", 1.0)
    listener = _Listener(reply, read_first)
    try:
        assert message in _bench_on_scheduler(listener.port, tmp_path, capsys)
    finally:
        listener.close()


def test_a_real_http_server_as_scheduler_is_one_line_within_the_connect_timeout(tmp_path, capsys,
                                                                                monkeypatch):
    import threading
    from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

    class Quiet(SimpleHTTPRequestHandler):
        def log_message(self, *args) -> None:
            pass

    monkeypatch.setattr("interpomdp.eval.executors.CONNECT_TIMEOUT", 1.0)
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    httpd.daemon_threads = True
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        _bench_on_scheduler(httpd.server_address[1], tmp_path, capsys)
    finally:
        httpd.shutdown()
        httpd.server_close()


def test_a_tls_scheduler_without_tls_settings_is_one_line(tmp_path, capsys):
    assert main(["bench", *ARGS, "--out", str(tmp_path / "out"), "--scheduler",
                 "tls://127.0.0.1:9"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "TLS settings" in err, err


def test_more_workers_than_cores_are_capped_with_a_warning(tmp_path, monkeypatch, caplog):
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: {0})
    config = BenchConfig(trials=1, methods=("oracle",), step_limit=200)
    with caplog.at_level(logging.WARNING, logger="interpomdp"):
        result = run_bench([str(SMALL)], config, tmp_path / "out", workers=999)
    assert "--workers 999 is more than the 1 cores of this machine: using 1" in caplog.text
    assert result.ran == 1 and not result.failed


def test_an_absurd_trial_count_is_refused_at_once_with_a_limit_to_raise(tmp_path, capsys):
    import time

    out = tmp_path / "out"
    t0 = time.monotonic()
    assert main(["bench", "--houses", str(SMALL), "--trials", "100000", "--out", str(out)]) == 1
    assert time.monotonic() - t0 < 5.0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "400,000 episodes" in err and "--max-episodes 20,000" in err
    assert not out.exists()
    config = BenchConfig(trials=3, methods=("oracle",), step_limit=50, max_episodes=3)
    assert run_bench([str(SMALL)], config, out).ran == 3  # at the limit


def test_houses_of_one_name_get_distinct_columns_and_trace_files(tmp_path):
    names = ("a/h.json", "b/h.json", "x y.json", "x_y.json")
    for name in names:
        (tmp_path / name).parent.mkdir(exist_ok=True)
        shutil.copy(SMALL, tmp_path / name)
    refs = [str(tmp_path / n) for n in names]
    traces = tmp_path / "tr"
    config = BenchConfig(trials=1, methods=("oracle",), step_limit=100, trace_dir=str(traces))
    result = run_bench(refs, config, tmp_path / "out")
    assert result.ran == 4 and not result.failed
    files = sorted(p.name for p in traces.glob("*.jsonl"))
    assert len(files) == 4, files
    assert "a_h_trial0_oracle.jsonl" in files and "x_y_trial0_oracle.jsonl" not in files
    header = next(line for line in (tmp_path / "out" / "table.md").read_text().splitlines()
                  if line.startswith("| Metric"))
    columns = [c.strip() for c in header.strip("|").split("|")][2:]
    assert len(set(columns)) == len(columns) == 3 * 3  # the first table: 3 houses x 3 targets
    assert {c.rsplit(" ", 1)[0] for c in columns} == {"a/h", "b/h", "x y"}


def _blocked_paths(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    return {"a file": (afile, "is a file"), "under a file": (afile / "tr", "lies under the file"),
            "unwritable": (Path("/proc/interpomdp-traces"), "cannot write in /proc")}


@pytest.mark.parametrize("case", ["a file", "under a file", "unwritable"])
def test_an_unusable_trace_dir_stops_the_bench_before_anything_is_written(tmp_path, capsys, case):
    trace_dir, message = _blocked_paths(tmp_path)[case]
    out = tmp_path / "out"
    assert main(["bench", *ARGS, "--out", str(out), "--trace-dir", str(trace_dir)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--trace-dir" in err and message in err, err
    assert not out.exists() and (tmp_path / "afile").read_text() == "keep me"


def test_resume_where_the_episode_log_is_a_folder_is_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "episodes.jsonl").mkdir(parents=True)
    assert main(["bench", *ARGS, "--out", str(out), "--resume"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a folder, not an episode log" in err, err
