"""What a house's known map alone decides, kept for the next mission in the same house."""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T")


def digest(*parts) -> bytes:
    """A 16-byte key of ``parts``: arrays by shape, dtype and bytes, anything else by its ``repr``."""
    out = hashlib.blake2b(digest_size=16)
    for part in parts:
        if isinstance(part, np.ndarray):
            out.update(repr((part.shape, part.dtype.str)).encode())
            out.update(np.ascontiguousarray(part).tobytes())
        else:
            out.update(repr(part).encode())
        out.update(b"|")
    return out.digest()


class PerHouse(Generic[T]):
    """The values of the last ``size`` houses used in this process, by :func:`digest` of what
    they are made from; the oldest is dropped first."""

    def __init__(self, size: int = 4):
        self.size = size
        self._kept: OrderedDict[bytes, T] = OrderedDict()

    def get(self, key: bytes, make: Callable[[], T]) -> T:
        """The value kept under ``key``, made by ``make()`` (and kept) if there is none."""
        value = self._kept.get(key)
        if value is None:
            value = self._kept[key] = make()
            while len(self._kept) > self.size:
                self._kept.popitem(last=False)
        self._kept.move_to_end(key)
        return value

    def clear(self) -> None:
        self._kept.clear()
