"""Inter-POMDP: a high-level POUCT over where the targets are, a low-level POMCP over how to get there,
joined by the low level's navigation costs (Q_init and informed rollouts)."""

from interpomdp.agents.inter_pomdp.agent import InterPOMDPAgent, InterPOMDPOptions

__all__ = ["InterPOMDPAgent", "InterPOMDPOptions"]
