"""Gymnasium environments on top of the simulator; importing this package registers them.

It sits on top of the stack: it uses ``world`` and ``sim``, and nothing in the library imports it.
"""

from interpomdp.envs.house_search import ENV_ID, HouseSearchEnv, register_envs

__all__ = ["ENV_ID", "HouseSearchEnv", "register_envs"]
