"""Search agents. Every method is reached by name through :func:`make_agent`.

Each agent sees the world only through :class:`interpomdp.robot.Robot`.
"""

from __future__ import annotations

import importlib

from interpomdp.errors import ConfigError, did_you_mean

# name -> "module:Class"; imported lazily so optional dependencies stay optional
AGENTS: dict[str, str] = {
    "inter-pomdp": "interpomdp.agents.inter_pomdp:InterPOMDPAgent",
    "one-step": "interpomdp.agents.one_step:OneStepAgent",  # Inter-POMDP without lookahead
    "cos-pomdp": "interpomdp.agents.cos_pomdp:COSPOMDPAgent",
    "csg-tl": "interpomdp.agents.csg_tl:CSGTLAgent",
    "greedy": "interpomdp.agents.greedy:GreedyAgent",
    "random": "interpomdp.agents.random_agent:RandomAgent",
    "oracle": "interpomdp.agents.oracle:OracleAgent",
}


def agent_class(name: str):
    if name not in AGENTS:
        raise ConfigError(f"unknown method {name!r}{did_you_mean(name, AGENTS)}; "
                          f"choose from {', '.join(AGENTS)}")
    module, cls = AGENTS[name].split(":")
    try:
        return getattr(importlib.import_module(module), cls)
    except ModuleNotFoundError as exc:
        if exc.name == module:
            raise ConfigError(f"method {name!r} is not available in this build") from None
        raise


def make_agent(name: str, episode=None, **options):
    """A fresh agent of method ``name``; ``options`` go to its constructor.

    A privileged method (the Oracle) is told ``episode``, the ground truth, by design; every other
    method sees the world only through the robot it is given.
    """
    cls = agent_class(name)
    if getattr(cls, "privileged", False):
        if episode is None:
            raise ConfigError(f"method {name!r} is told the ground truth: give it the episode")
        options["episode"] = episode
    return cls(**options)
