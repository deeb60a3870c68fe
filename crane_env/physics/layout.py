"""Flat float64 records declared once: field lengths in order, offsets generated.

The compiled kernels pass parameters, configuration, episode records and scratch space as flat
float64 arrays and address them by module-level integer offsets (numba freezes module globals
at compile time, so an offset costs nothing at run time). A record is declared once, as a
sequence of fields with their lengths; :meth:`Layout.field` hands out the offsets in order::

    CFG = Layout("cfg")
    C_DT = CFG.field()  # control period [s]
    C_VMAX = CFG.field(4)  # 4 rate limits
    C_SIZE = CFG.seal(globals(), "C_")

:meth:`Layout.seal` looks the field names up in the module's namespace (so a field is named
exactly once, on its own line) and freezes the table; :attr:`Layout.fields` then lists
``(name, offset, length)`` for documentation, decoding and tests.
"""

from __future__ import annotations

from typing import NamedTuple


class Field(NamedTuple):
    name: str
    offset: int
    length: int


class Layout:
    """Consecutive fields of a flat record (see the module docstring)."""

    def __init__(self, name: str):
        self.name = name
        self._lengths: list[int] = []
        self._fields: tuple[Field, ...] | None = None
        self.size = 0

    def field(self, length: int = 1) -> int:
        """Declare the next field (``length`` values) and return its offset."""
        if self._fields is not None:
            raise RuntimeError(f"layout {self.name!r} is sealed")
        if not (isinstance(length, int) and length >= 1):
            raise ValueError(f"field length must be an integer >= 1, got {length!r}")
        offset = self.size
        self._lengths.append(length)
        self.size += length
        return offset

    def seal(self, namespace: dict, prefix: str) -> int:
        """Name the fields from ``namespace`` (the module globals that start with ``prefix`` and hold
        a field's offset; ``*_SIZE`` names excluded), freeze the layout and return its size.

        Raises RuntimeError when a field has no name or two names (a declaration that is not one
        ``NAME = layout.field(n)`` line per field).
        """
        offsets = []
        o = 0
        for n in self._lengths:
            offsets.append(o)
            o += n
        names: dict[int, list[str]] = {off: [] for off in offsets}
        for key, value in namespace.items():
            if (key.startswith(prefix) and not key.endswith("_SIZE") and type(value) is int
                    and value in names):
                names[value].append(key)
        fields = []
        for off, n in zip(offsets, self._lengths, strict=True):
            if len(names[off]) != 1:
                raise RuntimeError(f"layout {self.name!r}: the field at offset {off} has names "
                                   f"{names[off]} (one expected)")
            fields.append(Field(names[off][0], off, n))
        self._fields = tuple(fields)
        return self.size

    @property
    def fields(self) -> tuple[Field, ...]:
        """``(name, offset, length)`` of every field, in order."""
        if self._fields is None:
            raise RuntimeError(f"layout {self.name!r} is not sealed yet")
        return self._fields

    def __getitem__(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(name)

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, size={self.size})"
