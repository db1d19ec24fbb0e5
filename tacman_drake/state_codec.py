"""A method's state as one numeric vector: the layout that packs a state object's fields into a
Drake discrete-state vector and reads them back.

The tactile methods keep their working state in the context as a discrete state vector (so a
user can log it with a ``VectorLogSink`` and no update deep-copies a Python object). Their code
reads and writes a plain object (a dataclass) at each update: :meth:`StateCodec.unpack` builds it
from the vector (every array a fresh copy), :meth:`StateCodec.pack` writes it back. The layout is
declared once, field by field, with the field kinds below; :meth:`StateCodec.slice` names where
a field lives in the vector (for output ports and for reading a log). :meth:`StateCodec.settle`
turns an object just packed into what :meth:`~StateCodec.unpack` would read back, keeping the
arrays that already are that, so that a method may carry the object over to its next update
instead of decoding the same vector again (:class:`tacman_drake.tactile.TactileMethod`).

Pure numpy, no pydrake: tested on its own (``tests/test_state_codec.py``).
"""

import math
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np


def _flag(value, out: np.ndarray) -> Optional[np.ndarray]:
    """An optional field's first slot: 1 if ``value`` is there; the slots for it, or None (zeroed)."""
    if value is None:
        out[:] = 0.0
        return None
    out[0] = 1.0
    return out[1:]


def _unflag(slots: np.ndarray) -> Optional[np.ndarray]:
    """An optional field's slots for its value, or None when its flag says there is none."""
    return slots[1:] if slots[0] else None


_FLOAT = np.dtype(float)


def is_plain_array(value, shape: tuple, dtype=_FLOAT) -> bool:
    """Whether ``value`` already is what an :class:`Array` field's ``get`` builds: a writeable,
    C-contiguous numpy array of ``shape`` and ``dtype``."""
    return (type(value) is np.ndarray and value.shape == shape and value.dtype == dtype
            and value.flags.carray)  # C-contiguous, aligned, writeable


class Field:
    """One field of a layout: ``size`` slots; ``put(value, out)`` writes it into the slots
    ``out`` (a view of the vector), ``get(slots)`` reads it back (arrays as copies). For
    :meth:`StateCodec.settle`: ``keeps(value)``, whether ``value`` already is what ``get`` reads
    back from the slots ``put(value)`` wrote, and ``settle(value, slots)``, that read-back (parts
    of ``value`` kept where they already are it)."""

    size: int

    def put(self, value, out: np.ndarray) -> None:
        raise NotImplementedError

    def get(self, slots: np.ndarray):
        raise NotImplementedError

    def keeps(self, value) -> bool:
        return False

    def settle(self, value, slots: np.ndarray):
        return value if self.keeps(value) else self.get(slots)


@dataclass(frozen=True)
class Scalar(Field):
    """A float (``kind="float"``), an int (``"int"``, stored exactly: |value| < 2⁵³) or a bool."""

    kind: str = "float"

    @property
    def size(self) -> int:
        return 1

    def put(self, value, out):
        out[0] = float(value)

    def get(self, slots):
        v = float(slots[0])
        if self.kind == "int":
            return int(v)
        if self.kind == "bool":
            return bool(v)
        return v

    def keeps(self, value) -> bool:
        t = type(value)
        if self.kind == "int":
            return t is int and abs(value) < 2 ** 53
        return t is (bool if self.kind == "bool" else float)


@dataclass(frozen=True)
class Array(Field):
    """An array of fixed ``shape`` (``dtype`` float or bool); ``optional``: the value may be None
    (one extra slot says which)."""

    shape: tuple
    dtype: type = float
    optional: bool = False

    def __post_init__(self):
        object.__setattr__(self, "_shape", tuple(self.shape))
        object.__setattr__(self, "_dtype", np.dtype(bool if self.dtype is bool else float))

    @property
    def size(self) -> int:
        return math.prod(self.shape) + (1 if self.optional else 0)

    def put(self, value, out):
        if self.optional:
            out = _flag(value, out)
            if out is None:
                return
        a = np.asarray(value, dtype=float)
        if a.shape != self._shape:
            raise ValueError(f"state field of shape {self.shape} given shape {a.shape}")
        out[:] = a.ravel()

    def get(self, slots):
        if self.optional:
            slots = _unflag(slots)
            if slots is None:
                return None
        a = np.array(slots, dtype=float).reshape(self._shape)
        return a.astype(bool) if self.dtype is bool else a

    def keeps(self, value) -> bool:
        # None: put wrote the flag 0 (a plain field would have raised)
        return value is None or is_plain_array(value, self._shape, self._dtype)


@dataclass(frozen=True)
class ArrayList(Field):
    """A list of ``count`` arrays of ``shape`` (e.g. one per pad); ``optional``: the whole list
    may be None."""

    count: int
    shape: tuple
    optional: bool = False

    def __post_init__(self):
        object.__setattr__(self, "_shape", tuple(self.shape))

    @property
    def size(self) -> int:
        return self.count * math.prod(self.shape) + (1 if self.optional else 0)

    def put(self, value, out):
        if self.optional:
            out = _flag(value, out)
            if out is None:
                return
        if len(value) != self.count:
            raise ValueError(f"state field holds {self.count} arrays, given {len(value)}")
        k = math.prod(self.shape)
        for i, a in enumerate(value):
            a = np.asarray(a, dtype=float)
            if a.shape != self._shape:
                raise ValueError(f"state field of shape {self.shape} given shape {a.shape}")
            out[i * k:(i + 1) * k] = a.ravel()

    def get(self, slots):
        if self.optional:
            slots = _unflag(slots)
            if slots is None:
                return None
        k = math.prod(self.shape)
        return [np.array(slots[i * k:(i + 1) * k], dtype=float).reshape(self._shape)
                for i in range(self.count)]

    def keeps(self, value) -> bool:
        return value is None or (type(value) is list and all(is_plain_array(a, self._shape) for a in value))


@dataclass(frozen=True)
class Recent(Field):
    """A list that grows, of which only the newest ``capacity`` entries (arrays of ``shape``) are
    ever read: packed as the newest ``capacity`` and a count (so ``len`` reads min(length,
    capacity))."""

    capacity: int
    shape: tuple

    def __post_init__(self):
        object.__setattr__(self, "_shape", tuple(self.shape))

    @property
    def size(self) -> int:
        return 1 + self.capacity * math.prod(self.shape)

    def put(self, value, out):
        keep = list(value)[-self.capacity:]
        k = math.prod(self.shape)
        out[0] = len(keep)
        out[1:] = 0.0
        for i, a in enumerate(keep):
            out[1 + i * k:1 + (i + 1) * k] = np.asarray(a, dtype=float).ravel()

    def get(self, slots):
        k = math.prod(self.shape)
        return [np.array(slots[1 + i * k:1 + (i + 1) * k], dtype=float).reshape(self.shape)
                for i in range(int(slots[0]))]

    def keeps(self, value) -> bool:
        return type(value) is list and len(value) <= self.capacity and all(
            is_plain_array(a, self._shape) for a in value)

    def settle(self, value, slots):
        if type(value) is list and all(is_plain_array(a, self._shape) for a in value):
            return value[-self.capacity:]  # the entries get reads back
        return self.get(slots)


@dataclass(frozen=True)
class Record(Field):
    """An object (or tuple) of sub-fields: ``make(**values)`` builds it back, ``parts(value)``
    gives its sub-field values by name; ``optional``: the value may be None. ``kind``: the type
    ``make`` builds, if a value of exactly that type whose parts all are what ``get`` reads back
    is itself what ``make`` would rebuild (a tuple: :func:`tuple_record`); None: settled by
    rebuilding."""

    fields: tuple  # ((name, Field), ...)
    make: Callable
    parts: Callable
    optional: bool = False
    kind: Optional[type] = None

    @property
    def size(self) -> int:
        return sum(f.size for _, f in self.fields) + (1 if self.optional else 0)

    def put(self, value, out):
        if self.optional:
            out = _flag(value, out)
            if out is None:
                return
        parts = self.parts(value)
        i = 0
        for name, f in self.fields:
            f.put(parts[name], out[i:i + f.size])
            i += f.size

    def get(self, slots):
        if self.optional:
            slots = _unflag(slots)
            if slots is None:
                return None
        values, i = {}, 0
        for name, f in self.fields:
            values[name] = f.get(slots[i:i + f.size])
            i += f.size
        return self.make(**values)

    def keeps(self, value) -> bool:
        if value is None:
            return self.optional
        if self.kind is None or type(value) is not self.kind:
            return False
        if isinstance(value, tuple) and len(value) != len(self.fields):
            return False  # (a longer tuple would be read back cut)
        parts = self.parts(value)
        return all(f.keeps(parts[name]) for name, f in self.fields)

    def settle(self, value, slots):
        if self.optional:
            if value is None:
                return None
            slots = slots[1:]
        parts = self.parts(value)
        values, i = {}, 0
        for name, f in self.fields:
            values[name] = f.settle(parts[name], slots[i:i + f.size])
            i += f.size
        return self.make(**values)


def tuple_record(names: Sequence[str], fields: Sequence[Field], *, optional: bool = False) -> Record:
    """A :class:`Record` for a tuple of ``len(names)`` values."""
    names = tuple(names)
    return Record(tuple(zip(names, fields)), make=lambda **v: tuple(v[n] for n in names),
                  parts=lambda t: dict(zip(names, t)), optional=optional, kind=tuple)


class StateCodec:
    """The layout of a state object of type ``cls`` (built with no arguments) over ``fields``:
    ((name, Field), ...). Attributes not in the layout are left at ``cls()``'s values by
    :meth:`unpack` (keep them out of the state or list them)."""

    def __init__(self, cls, fields: Sequence):
        self._cls = cls
        self._fields = tuple(fields)
        self._slices = {}
        i = 0
        for name, f in self._fields:
            if name in self._slices:
                raise ValueError(f"state field {name!r} declared twice")
            self._slices[name] = slice(i, i + f.size)
            i += f.size
        self.size = i
        self._layout = tuple((name, f, self._slices[name]) for name, f in self._fields)

    @property
    def names(self) -> tuple:
        return tuple(name for name, _ in self._fields)

    def slice(self, name: str) -> slice:
        """Where field ``name`` lives in the vector (an optional field's first slot is its flag)."""
        try:
            return self._slices[name]
        except KeyError:
            raise KeyError(f"no state field {name!r}; the fields are {', '.join(self._slices)}") from None

    def pack(self, state, out: Optional[np.ndarray] = None, *, settle: bool = False) -> np.ndarray:
        """The vector of ``state`` (into ``out`` if given); ``settle``: and, in the same pass,
        :meth:`settle` ``state`` on it."""
        v = np.zeros(self.size) if out is None else out
        for name, f, sl in self._layout:
            value = getattr(state, name)
            slots = v[sl]
            f.put(value, slots)
            if settle and not f.keeps(value):
                setattr(state, name, f.settle(value, slots))
        return v

    def unpack(self, vector) -> object:
        """A new state object from ``vector`` (arrays are copies: changing them changes nothing
        in the vector)."""
        v = np.asarray(vector, dtype=float)
        if v.shape != (self.size,):
            raise ValueError(f"a state vector of this layout has {self.size} entries, got {v.shape}")
        s = self._cls()
        for name, f, sl in self._layout:
            setattr(s, name, f.get(v[sl]))
        return s

    def settle(self, state, vector) -> None:
        """Makes ``state``, just packed into ``vector`` (:meth:`pack`), what :meth:`unpack` reads
        back from it, field by field (:meth:`Field.settle`): an array that already is what the
        decode would build (a float or bool array of the field's shape, C-contiguous, writeable)
        is kept, everything else (scalars, :class:`Recent` lists, views, other types) is read
        back. The object's own arrays must not be shared with other fields or other objects (the
        decode's would not be). Attributes outside the layout are left as they are."""
        v = np.asarray(vector, dtype=float)
        for name, f, sl in self._layout:
            value = getattr(state, name)
            if not f.keeps(value):
                setattr(state, name, f.settle(value, v[sl]))
