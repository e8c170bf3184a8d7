"""``interpomdp ros agent`` and ``interpomdp ros sim``: a planner driving a robot over ROS 2, and this
project's simulator standing in for that robot. Both take ``interpomdp run``'s mission options; ROS
parameters, remappings and the namespace follow ``--ros-args``."""

from __future__ import annotations

import argparse
import logging
import os
import time
from pathlib import Path

from interpomdp.commands.run import add_mission_options, check_args, mission, print_result
from interpomdp.errors import ConfigError

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ros", help="drive a robot over ROS 2 (agent) or serve the simulator (sim)",
                       description="The ROS 2 bridge (needs: pip install 'interpomdp[ros]'); the topics, "
                                   "frames and parameters are in docs/ros.md.")
    roles = p.add_subparsers(dest="role", metavar="ROLE", required=True)
    agent = roles.add_parser("agent", help="plan and drive a robot over ROS 2",
                             description="Plan a search mission and drive the robot on the ROS 2 "
                                         "topics of docs/ros.md until it declares. Without --targets "
                                         "the targets are drawn from the house and seed as "
                                         "'interpomdp run' draws them (for the simulated robot).")
    sim = roles.add_parser("sim", help="serve the simulator as a ROS 2 robot",
                           description="Serve one simulated episode as a ROS 2 robot (base, LiDAR, "
                                       "detector) and print its metrics when the mission ends.")
    for q in (agent, sim):
        add_mission_options(q)
        q.epilog = ("ROS 2 arguments come last, after --ros-args: e.g. --ros-args -p deadline_s:=10.0 "
                    "-r __ns:=/robot1 (parameters and topics: docs/ros.md)")
    sim.add_argument("--bag", metavar="DIR", type=Path,
                     help="record the mission as a rosbag2 folder DIR (MCAP), which "
                          "'interpomdp replay DIR' plays")
    sim.add_argument("--idle", metavar="S", type=float, default=30.0,
                     help="end the mission when the agent sends nothing for S seconds")
    sim.add_argument("--pace", metavar="S", type=float, default=0.0,
                     help="take S seconds over each motion primitive, as a real base does (default: "
                          "answer at once; keep S below the agent's deadline_s)")
    agent.set_defaults(func=run_agent, render=None)
    sim.set_defaults(func=run_sim, render=None)


def _ros_args(args: argparse.Namespace) -> list[str]:
    return ["interpomdp", *getattr(args, "ros_args", [])]


def _prepare(args: argparse.Namespace):
    from interpomdp.ros import require

    require()
    check_args(args)
    if args.model is not None:
        from interpomdp.knowledge.learned import MODEL_ENV

        os.environ[MODEL_ENV] = str(args.model)
    return mission(args)


def _spin_context(args: argparse.Namespace, name: str):
    # Fast DDS hands each message to a writer thread by default; written at once, a primitive's round
    # trip takes about 2 ms here instead of 3.4 (docs/ros.md); the user's setting wins
    os.environ.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
    import rclpy
    from rclpy.node import Node

    rclpy.init(args=_ros_args(args))
    return Node(name)


def run_agent(args: argparse.Namespace) -> int:
    from interpomdp.agents import agent_class, make_agent
    from interpomdp.eval.runner import episode_record
    from interpomdp.world.episode import AGENT_STREAM, episode_for, seed_stream

    grid, config = _prepare(args)
    if getattr(agent_class(args.method), "privileged", False):
        raise ConfigError(f"--method {args.method} reads the simulator's ground truth and cannot drive a "
                          "robot; choose another method")
    targets = config.episode.target_types or episode_for(grid, args.seed, config.episode_config).targets
    agent = make_agent(args.method, None, **config.agent_options)

    import rclpy
    from rclpy.executors import ExternalShutdownException

    from interpomdp.ros import contract
    from interpomdp.ros.robot import RosRobot
    from interpomdp.ros.rviz import RvizView
    from interpomdp.sim.simulator import known_map

    node = _spin_context(args, contract.AGENT_NODE)
    robot = None
    try:
        params = contract.declare_parameters(node)
        robot = RosRobot(node, known_map(grid, targets, config.sim), params)
        robot.wait_ready()
        view = RvizView(node, robot, params)
        view.watch(agent)
        t0 = time.perf_counter()
        agent.run(robot, seed_stream(args.seed, AGENT_STREAM))
        if not robot.done:
            log.warning("%s returned without declaring; declaring for it", args.method)
            robot.declare()
        wall = time.perf_counter() - t0
        view.flush()
    except (KeyboardInterrupt, ExternalShutdownException):
        if robot is not None:
            robot.stop()
        raise KeyboardInterrupt from None
    except BaseException:
        if robot is not None:
            robot.stop()
        raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print_result(episode_record(args.method, grid.name, args.seed, robot.metrics.as_dict(), wall,
                                agent.stats), args.json)
    return 0



def run_sim(args: argparse.Namespace) -> int:
    from interpomdp.agents.base import AgentStats
    from interpomdp.eval.runner import episode_record
    from interpomdp.sim.simulator import Simulator, robot_for
    from interpomdp.world.episode import SIM_STREAM, episode_for, seed_stream

    if args.idle <= 0:
        raise ConfigError(f"--idle must be positive, got {args.idle}")
    if not 0 <= args.pace < args.idle:
        raise ConfigError(f"--pace must be >= 0 and below --idle ({args.idle:g} s), got {args.pace}")
    grid, config = _prepare(args)
    episode = episode_for(grid, args.seed, config.episode_config)
    sim = Simulator(episode, config.sim, seed_stream(args.seed, SIM_STREAM))

    import rclpy
    from rclpy.executors import ExternalShutdownException

    from interpomdp.ros import contract
    from interpomdp.ros.sim_node import SimNode

    bag = None
    robot = robot_for(sim)
    if args.bag is not None:
        from interpomdp.ros.bag import BagRecorder

        bag = BagRecorder(args.bag, sim, args.method, args.seed)
        robot = bag.trace.wrap(robot)
    node = _spin_context(args, contract.SIM_NODE)
    t0 = time.perf_counter()
    try:
        params = contract.declare_parameters(node)
        server = SimNode(node, sim, params, robot, bag.message if bag else None, args.pace)
        server.serve(args.idle, params["startup_s"] + args.idle)
    except (KeyboardInterrupt, ExternalShutdownException):
        raise KeyboardInterrupt from None
    finally:
        wall = time.perf_counter() - t0
        node.destroy_node()
        rclpy.try_shutdown()
        result = episode_record(args.method, grid.name, args.seed, sim.metrics.as_dict(), wall, AgentStats())
        if bag is not None:
            bag.close(result)
    print_result(result, args.json)
    if bag is not None and not args.json:
        print(f"bag: {args.bag}")
    return 0
