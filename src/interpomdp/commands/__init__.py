"""CLI command groups: each module exposes ``register(subparsers)`` and sets ``func`` on its parsers.

``COMMANDS`` lists the modules ``interpomdp.cli`` loads, in help order.
"""

COMMANDS = ["house", "run", "replay", "relations", "bench", "ros"]
