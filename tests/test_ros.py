"""The ROS 2 bridge over real DDS: `interpomdp ros sim` and `interpomdp ros agent` as two processes.

Traffic stays on this machine: discovery limited to localhost, a ROS_DOMAIN_ID per test and, where
the machine allows it, every process inside a private network namespace with only loopback up.
Skipped without the ros extra unless INTERPOMDP_REQUIRE_ROS=1 (CI), where a missing extra fails.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from interpomdp import cli
from interpomdp.agents import AGENTS

try:
    import rclpy  # noqa: F401
    import rosbags  # noqa: F401
    HAVE_ROS = True
except ImportError:
    HAVE_ROS = False

if not HAVE_ROS and os.environ.get("INTERPOMDP_REQUIRE_ROS") != "1":
    pytest.skip("the ros extra is not installed (pip install 'interpomdp[ros]')", allow_module_level=True)

# one worker runs these one after another: each starts two or three DDS processes with deadlines, and
# two such tests at once beside the rest of the suite starve them on a 2-core machine
pytestmark = pytest.mark.xdist_group("ros")

MISSION = ["--generate", "3", "--targets", "Apple", "--seed", "1"]
SEARCH = ["--generate", "3", "--seed", "1"]  # three targets: long enough for a detector to be heard
LONG = ["--generate", "3", "--seed", "0", "--method", "random"]  # a mission long enough to interrupt
# an agent where no other one can be: a short listen for another agent driving the base (default 2 s)
ALONE = "-p discovery_s:=0.2"
# 20..219, distinct per test in this run: each of the two pytest-xdist workers has its own hundred
_worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw") or 0) % 2
_domains = itertools.count(20 + 100 * _worker + (os.getpid() % 10) * 8)


def _netns_prefix() -> list[str]:
    """A private network namespace with only loopback up, where this machine lets us make one."""
    if shutil.which("unshare") and shutil.which("ip"):
        probe = subprocess.run(["unshare", "-n", "sh", "-c", "ip link set lo up"], capture_output=True)
        if probe.returncode == 0:
            return ["unshare", "-n", "sh", "-c", 'ip link set lo up && exec "$@"', "sh"]
    sys.stderr.write("note: no private network namespace here; relying on localhost-only discovery\n")
    return []


NETNS = _netns_prefix()


class Pair:
    """A shell in one network namespace running several interpomdp processes on one ROS domain."""

    def __init__(self, tmp_path):
        self.tmp = tmp_path
        self.env = {**os.environ, "ROS_DOMAIN_ID": str(next(_domains)),
                    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        self.env.pop("ROS_STATIC_PEERS", None)

    def run(self, script: str, timeout: float = 120) -> subprocess.CompletedProcess:
        """Run ``script`` (bash, with $PY the interpreter) in the namespace."""
        path = self.tmp / "pair.sh"
        path.write_text("set -u\nPY=" + sys.executable + "\n" + textwrap.dedent(script))
        return subprocess.run([*NETNS, "bash", str(path)], env=self.env, cwd=self.tmp, capture_output=True,
                              text=True, timeout=timeout)


def _cli(*args: str) -> str:
    return "$PY -m interpomdp.cli " + " ".join(args)


def _in_process(method: str, mission: list[str]) -> dict:
    """`interpomdp run --json`, in this process (no DDS)."""
    with contextlib.redirect_stdout(io.StringIO()) as out:
        assert cli.main(["run", *mission, "--method", method, "--json"]) == 0
    return json.loads(out.getvalue())


def _metrics(record: dict) -> tuple:
    return record["success"], record["end_reason"], record["targets"], record["total"]


# prints "moving" once the agent's trajectory holds a few poses
MOVING = """
        import rclpy
        from nav_msgs.msg import Path
        from interpomdp.ros import contract
        rclpy.init(); n = rclpy.create_node("moving"); got = []
        n.create_subscription(Path, "trajectory", lambda m: got.append(len(m.poses)),
                              contract.reliable(1, latched=True))
        while not got or got[-1] < 5: rclpy.spin_once(n, timeout_sec=0.1)
        print("moving", flush=True)
    """

METHODS = [m for m in AGENTS if m != "oracle"]


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_mission_over_dds_equals_in_process(tmp_path, method):
    # the reference first: it compiles (and caches on disk) the kernels both processes below load,
    # which on a fresh checkout would otherwise hold the sim's first answer past the agent's deadline
    want = _metrics(_in_process(method, [*MISSION]))
    pair = Pair(tmp_path)
    mission = " ".join([*MISSION, "--method", method])
    got = pair.run(f"""
        {_cli("ros sim", mission, "--json")} > sim.json 2> sim.err &
        SIM=$!
        {_cli("ros agent", mission, "--json", "--ros-args", ALONE)} > agent.json 2> agent.err
        echo "agent $?" > rc
        wait $SIM; echo "sim $?" >> rc
    """)
    rc = (tmp_path / "rc").read_text()
    errors = (tmp_path / "agent.err").read_text() + (tmp_path / "sim.err").read_text()
    assert rc == "agent 0\nsim 0\n", rc + errors + got.stderr
    agent = json.loads((tmp_path / "agent.json").read_text())
    sim = json.loads((tmp_path / "sim.json").read_text())
    assert _metrics(sim) == want  # what the simulated robot counted
    assert _metrics(agent) == want  # what the agent counted from the topics alone


def test_agent_refuses_the_oracle_and_names_the_extra_when_missing(tmp_path):
    out = subprocess.run([*NETNS, sys.executable, "-m", "interpomdp.cli", "ros", "agent", "--method",
                          "oracle"], env=Pair(tmp_path).env, capture_output=True, text=True)
    assert out.returncode == 1
    assert out.stderr.count("\n") == 1 and "ground truth" in out.stderr


def test_a_sim_pace_outside_its_range_is_refused_in_one_line(tmp_path):
    pair = Pair(tmp_path)
    for pace in ("-1", "30"):
        out = pair.run(f"{_cli('ros sim', '--pace', pace)}")
        assert out.returncode == 1 and out.stderr.count("\n") == 1 and "--pace" in out.stderr, out.stderr


def test_sim_killed_mid_mission_stops_the_robot_within_the_deadline(tmp_path):
    pair = Pair(tmp_path)
    # the agent's commands are watched on cmd_vel: the last one must be a zero velocity
    watcher = tmp_path / "watch.py"
    watcher.write_text(textwrap.dedent("""
        import sys, time, rclpy
        from geometry_msgs.msg import Twist
        rclpy.init(); n = rclpy.create_node("watch"); got = []
        n.create_subscription(Twist, "cmd_vel", lambda m: got.append(m), 10)
        t0 = time.time()
        while time.time() - t0 < float(sys.argv[1]) and not got: rclpy.spin_once(n, timeout_sec=0.1)
        print("stops", sum(m.linear.x == 0 and m.angular.z == 0 for m in got))
    """))
    (tmp_path / "moving.py").write_text(textwrap.dedent(MOVING))
    t0 = time.monotonic()
    got = pair.run(f"""
        $PY watch.py 45 > stops.out &
        $PY moving.py > watch.out &
        {_cli("ros sim", *LONG)} > /dev/null 2> sim.err &
        SIM=$!
        {_cli("ros agent", *LONG, "--ros-args -p deadline_s:=2.0", ALONE)} >agent.out 2>agent.err &
        AGENT=$!
        # kill the sim once the mission runs (the agent's trajectory has poses)
        timeout 40 bash -c 'until grep -q moving watch.out 2>/dev/null; do sleep 0.2; done'
        kill -9 $SIM
        wait $AGENT
        echo $? > rc
        wait
    """, timeout=90)
    elapsed = time.monotonic() - t0
    err = (tmp_path / "agent.err").read_text().strip().splitlines()
    assert (tmp_path / "rc").read_text().strip() == "1", got.stderr
    assert len(err) == 1 and "robot stopped" in err[0] and "within 2.0 s" in err[0], err
    assert elapsed < 60
    assert int((tmp_path / "stops.out").read_text().split()[1]) >= 1


FAKE_BASE = """
    import math, sys, time, rclpy
    from nav_msgs.msg import OccupancyGrid, Odometry
    from interpomdp.ros import contract
    from interpomdp.ros.sim_node import occupancy_data
    from interpomdp.world.houses import load_grid
    rclpy.init(); n = rclpy.create_node("fake_base")
    grid = load_grid(generate=3)
    m = OccupancyGrid(); m.header.frame_id = "map"; m.info.resolution = grid.geometry.cell
    m.info.height, m.info.width = grid.shape
    m.info.origin.position.x, m.info.origin.position.y = grid.geometry.origin
    m.data = occupancy_data(grid).reshape(-1).tolist()
    latched = contract.reliable(1, latched=True)
    n.create_publisher(OccupancyGrid, "map", latched).publish(m)
    # odometry until the first primitive, which it acknowledges; then silence: odometry that stopped
    from action_msgs.msg import GoalStatus
    from geometry_msgs.msg import PoseStamped
    pub = n.create_publisher(Odometry, "odom", contract.reliable())
    status = n.create_publisher(GoalStatus, "primitive/status", contract.reliable())
    goals = []
    def on_goal(g):
        goals.append(g); s = GoalStatus(status=GoalStatus.STATUS_SUCCEEDED)
        s.goal_info.stamp = g.header.stamp; status.publish(s)
    n.create_subscription(PoseStamped, "primitive/goal", on_goal, contract.reliable())
    x, y = grid.geometry.to_world(20, 20)
    t0 = time.time()
    while time.time() - t0 < 60:
        if not goals:
            o = Odometry(); o.header.frame_id = "odom"; contract.set_stamp(o.header.stamp, 0)
            contract.set_pose(o.pose.pose, x, y, 0.0); pub.publish(o)
        rclpy.spin_once(n, timeout_sec=0.05)
"""


def test_odometry_that_stops_ends_the_mission_with_a_clear_error(tmp_path):
    pair = Pair(tmp_path)
    (tmp_path / "base.py").write_text(textwrap.dedent(FAKE_BASE))
    pair.run(f"""
        $PY base.py &
        BASE=$!
        {_cli("ros agent", *MISSION, "--method random --ros-args -p deadline_s:=1.5", ALONE)} >agent.out \
            2>agent.err
        echo $? > rc
        kill $BASE
    """, timeout=60)
    err = (tmp_path / "agent.err").read_text().strip().splitlines()
    assert (tmp_path / "rc").read_text().strip() == "1"
    assert len(err) == 1 and "robot stopped" in err[0], err
    assert "no odometry on /odom after" in err[0] and "within 1.5 s" in err[0]


GARBAGE = """
    import json, time, rclpy
    from std_msgs.msg import String
    rclpy.init(); n = rclpy.create_node("bad_detector")
    pub = n.create_publisher(String, "detections", 10)
    print("publishing", flush=True)
    def body(frame, entries):
        s, ns = divmod(time.time_ns(), 10**9)
        return json.dumps({"header": {"stamp": {"sec": s, "nanosec": ns}, "frame_id": frame},
                           "detections": entries})
    nan = {"class": "Apple", "score": 1, "position": {"x": float("nan"), "y": 1.0, "z": 0.0}}
    alien = {"class": "Flux Capacitor", "score": 1, "position": {"x": 1.0, "y": 1.0, "z": 0.0}}
    t0 = time.time()
    while time.time() - t0 < 60:
        for text in (body("map", [nan]), body("map", [alien]), body("camera", [nan]), "not json"):
            pub.publish(String(data=text))
        rclpy.spin_once(n, timeout_sec=0.1)  # 40 bad messages a second, not a busy loop
"""


def test_garbage_from_a_detector_is_ignored_with_one_warning(tmp_path):
    want = _metrics(_in_process("greedy", SEARCH))  # first: the kernels compiled and cached
    pair = Pair(tmp_path)
    (tmp_path / "garbage.py").write_text(textwrap.dedent(GARBAGE))
    pair.run(f"""
        $PY garbage.py > garbage.out &
        BAD=$!
        timeout 40 bash -c 'until grep -q publishing garbage.out 2>/dev/null; do sleep 0.1; done'
        {_cli("ros sim", *SEARCH, "--method greedy")} > /dev/null 2> sim.err &
        SIM=$!
        {_cli("ros agent", *SEARCH, "--method greedy --json")} > agent.json 2> agent.err
        echo $? > rc
        wait $SIM; kill $BAD
    """)
    assert (tmp_path / "rc").read_text().strip() == "0", (tmp_path / "agent.err").read_text()
    warnings = [line for line in (tmp_path / "agent.err").read_text().splitlines() if "WARNING" in line]
    assert len(warnings) == 1 and "detector output ignored" in warnings[0], warnings
    got = json.loads((tmp_path / "agent.json").read_text())
    assert _metrics(got) == want


def test_a_second_agent_on_one_domain_refuses_to_start(tmp_path):
    pair = Pair(tmp_path)
    (tmp_path / "moving.py").write_text(textwrap.dedent(MOVING))
    pair.run(f"""
        $PY moving.py > watch.out &
        {_cli("ros sim", *LONG, "--pace 0.01")} > /dev/null 2> sim.err &
        SIM=$!
        {_cli("ros agent", *LONG, "--ros-args", ALONE)} > first.out 2> first.err &
        FIRST=$!
        timeout 40 bash -c 'until grep -q moving watch.out 2>/dev/null; do sleep 0.2; done'
        {_cli("ros agent", *LONG)} > second.out 2> second.err
        echo $? > rc
        kill $SIM $FIRST; wait
    """)
    err = (tmp_path / "second.err").read_text().strip().splitlines()
    assert (tmp_path / "rc").read_text().strip() == "1"
    assert len(err) == 1 and "another agent" in err[0] and "__ns" in err[0], err


def test_bag_records_the_mission_and_replays(tmp_path):
    pair = Pair(tmp_path)
    pair.run(f"""
        {_cli("ros sim", *MISSION, "--method greedy", "--bag mission")} > sim.out 2> sim.err &
        SIM=$!
        {_cli("ros agent", *MISSION, "--method greedy --ros-args", ALONE)} >agent.out 2>agent.err
        wait $SIM
    """)
    assert (tmp_path / "mission" / "metadata.yaml").is_file(), (tmp_path / "sim.err").read_text()
    from rosbags.rosbag2 import Reader

    with Reader(tmp_path / "mission") as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert reader.message_count > 10
    assert topics["/odom"] == "nav_msgs/msg/Odometry" and topics["/scan"] == "sensor_msgs/msg/LaserScan"
    out = subprocess.run([sys.executable, "-m", "interpomdp.cli", "replay", str(tmp_path / "mission"),
                          "--html", str(tmp_path / "page.html")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "greedy" in out.stdout and (tmp_path / "page.html").stat().st_size > 1000


def test_ctrl_c_stops_the_agent_cleanly(tmp_path):
    env = {**Pair(tmp_path).env}
    agent = subprocess.Popen([*NETNS, sys.executable, "-m", "interpomdp.cli", "ros", "agent", *MISSION],
                             env=env, stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(3)
    os.killpg(agent.pid, signal.SIGINT)
    _, err = agent.communicate(timeout=20)
    assert agent.returncode == 130, err
    assert err.strip().splitlines()[-1] == "interpomdp: interrupted"


def test_an_unknown_executor_parameter_is_refused_in_one_line(tmp_path):
    pair = Pair(tmp_path)
    pair.run(f"""
        {_cli("ros agent", *MISSION, "--ros-args -p executor:=threads")} > agent.out 2> agent.err
        echo $? > rc
    """)
    err = (tmp_path / "agent.err").read_text().strip().splitlines()
    assert (tmp_path / "rc").read_text().strip() == "1"
    assert err == ["interpomdp: error: ROS parameter executor must be 'events' or 'single', got 'threads'"]
