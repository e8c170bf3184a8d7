"""The project's error types: each one names what was wrong with the input, never a deep traceback."""


class InterPOMDPError(Exception):
    """Base class for errors caused by bad input or configuration (the CLI prints them on one line)."""


class HouseError(InterPOMDPError):
    """A house file or generated house is unusable: corrupt, schema-violating, unknown asset, disconnected."""


class ConfigError(InterPOMDPError):
    """An option or argument has an invalid value (unknown object type, method, backend, ...)."""


class BeliefError(InterPOMDPError):
    """A belief cannot be built or updated: invalid probabilities, or no mass left after an update."""
