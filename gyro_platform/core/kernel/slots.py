"""
Tables of named slots: a float vector's layout declared once, its indices generated from it.

A :class:`Table` is the ordered declaration of a vector's fields (:class:`Slot`: a name, a width,
what it holds).  From it come the start of every field (module-level int constants in
:mod:`.layout`, compile-time constants for numba), the vector's size, and by name the index or
slice of a field (:meth:`Table.index`, for Python code) or the frozen table of starts
(:meth:`Table.starts`, for numba code outside the kernel that reads a vector by field).
"""
from __future__ import annotations

from collections import namedtuple
from typing import NamedTuple

import numpy as np


class Slot(NamedTuple):
    """One field of a vector: its name, width (floats) and meaning; ``symbol`` names its int."""

    name: str
    width: int
    meaning: str
    symbol: str = ''


class Table:
    """
    The slots of one vector, in order: their starts and the vector's size.

    ``prefix`` makes the int constant of a slot: prefix + (its symbol or its name upper-cased).
    """

    def __init__(self, prefix: str, slots: tuple[Slot, ...]):
        self.prefix = prefix
        self.slots = tuple(slots)
        self.start: dict[str, int] = {}
        self.width: dict[str, int] = {}
        at = 0
        for slot in self.slots:
            if slot.name in self.start:
                raise ValueError(f'slot {slot.name!r} declared twice')
            self.start[slot.name], self.width[slot.name] = at, slot.width
            at += slot.width
        self.size = at
        self._index = {name: start if self.width[name] == 1 else
                       slice(start, start + self.width[name])
                       for name, start in self.start.items()}

    def constants(self) -> dict[str, int]:
        """Return the int constant of every slot by its symbol (prefix + NAME)."""
        return {self.prefix + (slot.symbol or slot.name.upper()): self.start[slot.name]
                for slot in self.slots}

    def index(self, name: str) -> int | slice:
        """Return where field ``name`` is: an int for a single float, else a slice."""
        return self._index[name]

    def starts(self, type_name: str):
        """Return a frozen named tuple of every field's start, by field name."""
        return namedtuple(type_name, [slot.name for slot in self.slots])(
            *(self.start[slot.name] for slot in self.slots))

    def pack(self, values: dict) -> np.ndarray:
        """Return the vector of ``values`` by field name; every field must be given."""
        if values.keys() != self.start.keys():
            missing = [slot.name for slot in self.slots if slot.name not in values]
            raise ValueError(f'fields missing {missing}, unknown '
                             f'{sorted(set(values) - set(self.start))}')
        vector = np.zeros(self.size)
        index = self._index
        for name, value in values.items():
            vector[index[name]] = value
        return vector
