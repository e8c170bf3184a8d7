"""The project's error types: each one names what was wrong with the input, never a deep traceback."""

import reprlib

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother, _REPR.maxlist, _REPR.maxdict = 2, 50, 50, 4, 4


class InterPOMDPError(Exception):
    """Base class for errors caused by bad input or configuration (the CLI prints them on one line)."""


class HouseError(InterPOMDPError):
    """A house file or generated house is unusable: corrupt, schema-violating, unknown asset, disconnected."""


class ConfigError(InterPOMDPError):
    """An option or argument has an invalid value (unknown object type, method, backend, ...)."""


class BeliefError(InterPOMDPError):
    """A belief cannot be built or updated: invalid probabilities, or no mass left after an update."""


def did_you_mean(name: str, choices) -> str:
    """`` (did you mean 'x'?)`` naming the choices closest to a mistyped ``name``, or ``""``."""
    import difflib

    choices = [str(c) for c in choices]
    folded = {c.lower(): c for c in choices}
    close = [folded[name.lower()]] if name.lower() in folded else \
        [folded[c] for c in difflib.get_close_matches(name.lower(), list(folded), n=3, cutoff=0.6)]
    if not close:
        return ""
    return f" (did you mean {' or '.join(repr(c) for c in close)}?)"


def shown(value, limit: int = 60) -> str:
    """A short repr of any value for a message, however deep, long or large."""
    try:
        text = _REPR.repr(value)
    except (ValueError, RecursionError):  # an int beyond Python's digit limit
        return f"<a {type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."
