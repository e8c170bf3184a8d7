"""COS-POMDP (Zheng et al., "Towards Optimal Correlational Object Search", ICRA 2022), rebuilt from
its paper and its code (``cospomdp_complete``), run target by target as the Inter-POMDP paper adapts
it. Side by side with the paper:

- :mod:`.options`: its parameters (section V's AI2-THOR runs);
- :mod:`.models`: the state, belief and correlational observation model (section IV-A, IV-B);
- :mod:`.planner`: the topological high level and the local low level (section IV-C);
- :mod:`.agent`: the planning and execution loop, its observations and its Done.

What differs from the original, and why, is in ``docs/baselines.md``.
"""

from interpomdp.agents.cos_pomdp.agent import COSPOMDPAgent
from interpomdp.agents.cos_pomdp.models import CorrelationalBelief
from interpomdp.agents.cos_pomdp.options import COSPOMDPOptions
from interpomdp.agents.cos_pomdp.planner import (
    LocalModel,
    TopoGraph,
    TopoPOMDP,
    link_places,
    sample_places,
)

__all__ = ["COSPOMDPAgent", "COSPOMDPOptions", "CorrelationalBelief", "LocalModel", "TopoGraph",
           "TopoPOMDP", "link_places", "sample_places"]
