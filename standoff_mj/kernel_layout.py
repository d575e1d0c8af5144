"""Flat-vector layouts of the compiled kernels, generated from their blocks' dataclasses.

A kernel (:mod:`standoff_mj.jit`) reads its parameters and state from float64 vectors at
integer offsets. Written by hand, those offsets are a second copy of the dataclass beside
it, and a field added to the dataclass but never packed is silently ignored. A
:class:`Layout` generates the offsets instead, in declaration order, from

* :class:`Fields` parts: one slot per field of a frozen parameter dataclass (the slot has
  the field's name), except the fields the block turns into another slot (``derived``:
  ``{field: slot}``, the block computes that slot's value) and the fields the kernel never
  sees (``host``: ``{field: why}``, read by the block in Python);
* plain slots: a name, or ``(name, size)`` for a sub-vector.

:meth:`Layout.pack` builds the vector from the dataclass instances and the other slots'
values. The kernels keep module-level integer constants (numba freezes them at compile
time; the interpreted twin reads the same ints), taken from the layout by name:
``P_KP, P_KI = PRM.offsets("kp", "ki")``. A slot no constant was taken for is read by no
kernel: :meth:`Layout.pack` and :meth:`Layout.zeros` raise :class:`LayoutError` naming it
(so a field added to a parameter class must be read, or declared host, before anything
runs), as they do for a slot left without a value, a value of the wrong size, or an
instance of another class. tests/test_kernel_layout.py also checks that every such constant
is used in its module.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

__all__ = ["Fields", "Layout", "LayoutError"]


class LayoutError(ValueError):
    """A layout declared, or a vector packed, inconsistently with its dataclasses."""


@dataclasses.dataclass(frozen=True)
class Fields:
    """The slots one parameter dataclass fills, under the keyword ``role`` of
    :meth:`Layout.pack`.

    cls: the frozen dataclass; derived: ``{field: slot}`` for fields the block turns into
    the value of another slot (given to :meth:`Layout.pack` by the slot's name; a slot may
    be ``(name, size)``); host: ``{field: why}`` for fields the kernel does not read;
    optional: the role may be ``None``, which zeroes every slot of this part (``extra``
    included); extra: slots that belong to this part without coming from a field (given
    by name; zeroed with the part); prefix: put before every slot name of this part (two
    classes with a field of the same name in one layout).
    """

    role: str
    cls: type
    derived: Mapping[str, str | tuple[str, int]] = dataclasses.field(default_factory=dict)
    host: Mapping[str, str] = dataclasses.field(default_factory=dict)
    optional: bool = False
    extra: tuple[str | tuple[str, int], ...] = ()
    prefix: str = ""

    def __post_init__(self) -> None:
        if not dataclasses.is_dataclass(self.cls):
            raise LayoutError(f"Fields({self.role!r}): {self.cls!r} is not a dataclass")
        names = {f.name for f in dataclasses.fields(self.cls)}
        for kind, table in (("derived", self.derived), ("host", self.host)):
            unknown = sorted(set(table) - names)
            if unknown:
                raise LayoutError(
                    f"Fields({self.role!r}): {kind} names no field of "
                    f"{self.cls.__name__}: {unknown}"
                )
        both = sorted(set(self.derived) & set(self.host))
        if both:
            raise LayoutError(f"Fields({self.role!r}): both derived and host: {both}")

    def slots(self) -> list[tuple[str, int, str | None]]:
        """``(slot, size, field)`` in field order (a derived slot where its first field is;
        field ``None``: the block gives its value), then ``extra``; names prefixed."""
        out: list[tuple[str, int, str | None]] = []
        seen: set[str] = set()
        pre = self.prefix
        for f in dataclasses.fields(self.cls):
            if f.name in self.host:
                continue
            if f.name in self.derived:
                name, size = _slot(self.derived[f.name])
                if name not in seen:
                    seen.add(name)
                    out.append((pre + name, size, None))
                continue
            out.append((pre + f.name, 1, f.name))
        out.extend((pre + n, size, None) for n, size in map(_slot, self.extra))
        return out


def _slot(s: str | tuple[str, int]) -> tuple[str, int]:
    if isinstance(s, str):
        return s, 1
    name, size = s
    if not (isinstance(size, int) and size >= 1):
        raise LayoutError(f"slot {name!r}: size must be a positive int, got {size!r}")
    return name, size


class Layout:
    """Offsets of named slots in one flat float64 vector (see the module docstring).

    name: what the vector is, for errors; parts: :class:`Fields` and plain slots (``name``
    or ``(name, size)``), laid out in this order.
    """

    def __init__(self, name: str, *parts: Fields | str | tuple[str, int]) -> None:
        self.name = name
        self._offset: dict[str, int] = {}
        self._size: dict[str, int] = {}
        self._parts: list[Fields] = []
        self._part_of: dict[str, Fields] = {}
        self._field_slots: dict[str, list[tuple[str, str]]] = {}  # role -> (slot, field)
        self._claimed: set[str] = set()  # slots a kernel constant was taken for
        n = 0

        def add(name: str, size: int, part: Fields | None) -> None:
            nonlocal n
            if name in self._offset:
                raise LayoutError(f"{self.name}: slot {name!r} declared twice")
            self._offset[name], self._size[name] = n, size
            if part is not None:
                self._part_of[name] = part
            n += size

        for part in parts:
            if isinstance(part, Fields):
                if any(p.role == part.role for p in self._parts):
                    raise LayoutError(f"{self.name}: role {part.role!r} declared twice")
                self._parts.append(part)
                self._field_slots[part.role] = []
                for slot, size, fname in part.slots():
                    add(slot, size, part)
                    if fname is not None:
                        self._field_slots[part.role].append((slot, fname))
            else:
                add(*_slot(part), None)
        self.size = n

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, size={self.size})"

    @property
    def slots(self) -> dict[str, tuple[int, int]]:
        """``{slot: (offset, size)}`` in order."""
        return {k: (self._offset[k], self._size[k]) for k in self._offset}

    def offsets(self, *names: str) -> tuple[int, ...]:
        """The first index of each named slot (for a kernel's module constants; a slot no
        constant was taken for is an error where the vector is made)."""
        try:
            out = tuple(self._offset[k] for k in names)
        except KeyError as e:
            raise LayoutError(f"{self.name}: no slot {e.args[0]!r}") from None
        self._claimed.update(names)
        return out

    def check_read(self) -> None:
        """Raise :class:`LayoutError` naming every slot no kernel constant was taken for
        (:meth:`offsets`): a field added to a parameter class lands in the layout, and the
        kernel that never reads it must not run as if it did."""
        unread = [k for k in self._offset if k not in self._claimed]
        if unread:
            owners = {k: self._part_of[k].cls.__name__ for k in unread if k in self._part_of}
            raise LayoutError(
                f"{self.name}: no kernel reads slot(s) {unread}"
                + (f" (fields of {sorted(set(owners.values()))})" if owners else "")
                + ": read them in the kernel, or declare the field host with its reason"
            )

    def zeros(self) -> np.ndarray:
        """A vector of this layout, all zeros (a state's initial value)."""
        self.check_read()
        return np.zeros(self.size)

    def pack(self, **values: object) -> np.ndarray:
        """The vector: each :class:`Fields` part from the instance given by its role (its
        direct fields' values; ``None`` zeroes an optional part), every other slot from the
        value given by its name (a float, or a sequence of the slot's size).

        Raises :class:`LayoutError` naming the field or slot: a slot no kernel reads
        (:meth:`check_read`), an instance of another class, a slot without a value, an
        unknown name, a value of the wrong size.
        """
        self.check_read()
        out = np.zeros(self.size)
        given = dict(values)
        from_fields: set[str] = set()  # slots filled from an instance, or zeroed with it
        for part in self._parts:
            if part.role not in given:
                raise LayoutError(f"{self.name}: no value for {part.role!r}")
            obj = given.pop(part.role)
            if obj is None:
                if not part.optional:
                    raise LayoutError(f"{self.name}: {part.role!r} may not be None")
                from_fields.update(k for k, p in self._part_of.items() if p is part)
                continue
            if type(obj) is not part.cls:
                raise LayoutError(
                    f"{self.name}: {part.role!r} must be a {part.cls.__name__}, "
                    f"got {type(obj).__name__}"
                )
            for slot, fname in self._field_slots[part.role]:
                out[self._offset[slot]] = float(getattr(obj, fname))
                from_fields.add(slot)
        for name, i in self._offset.items():
            if name in from_fields:
                if name in given:
                    raise LayoutError(
                        f"{self.name}: slot {name!r} comes from "
                        f"{self._part_of[name].role!r}, not a value"
                    )
                continue
            if name not in given:
                raise LayoutError(f"{self.name}: no value for slot {name!r}")
            value = np.asarray(given.pop(name), dtype=float).ravel()
            size = self._size[name]
            if value.size != size:
                raise LayoutError(
                    f"{self.name}: slot {name!r} takes {size} value(s), got {value.size}"
                )
            out[i : i + size] = value
        if given:
            raise LayoutError(f"{self.name}: no slot or role {sorted(given)}")
        return out
