"""`one-step`: Inter-POMDP without lookahead, the control for the paper's thesis that planning pays.

Everything is Inter-POMDP's (beliefs b and b', maps, shortlist, vantage points, low-level costs, the
low-level POMCP, execution) except the high-level decision: instead of a POUCT search, the robot takes
the action of best Q_init at the root: the one-step value of the high level's objective (with the
default ``objective="time"``, ``P(detect) x b'`` of a location times the rest of each target's search,
minus the cost of getting there once per target missing; with ``"finds"``, ``find_reward x P(detect) x
b'`` minus the cost; Search alike). It never simulates a step ahead. On the same episodes, the
difference between the two methods is what the high level's lookahead is worth.
"""

from __future__ import annotations

import numpy as np

from interpomdp.agents.inter_pomdp.agent import InterPOMDPAgent
from interpomdp.agents.inter_pomdp.high_level import HighLevelModel, RootBelief
from interpomdp.planning.model import SearchHooks


class OneStepAgent(InterPOMDPAgent):
    """Inter-POMDP with the high level replaced by the best one-step Q_init action."""

    name = "one-step"

    def _decide(self, m, model: HighLevelModel, hooks: SearchHooks, root: RootBelief) -> int:
        state = root.sample(m.rng)  # Q_init reads the node, found mask and sensed flag, not locs
        actions = [a for a in model.legal_actions(state) if a != model.declare]
        values, _ = model.q_init(state, 0, actions, self.options)
        self.stats.simulations.append(0)
        return actions[int(np.argmax(values))]
