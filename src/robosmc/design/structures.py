"""Compiled structures built from one field specification: state that a compiled tick owns.

A :class:`Structure` is a named list of ``(field, Numba type)`` pairs. From
it come the compiled type (a Numba structure reference, which a compiled
function takes as one argument and whose fields it reads and writes in
place), the constructor :meth:`Structure.new` (which checks that every
field is given, and no other), and the Python view of an instance, a
:class:`Struct`, whose fields are read and written by name (``st.phi``,
``st.phi = new``). Nothing else repeats the field list: kernels name the
fields they use, Python reads them through the same names.

A field may be another structure (its :attr:`Structure.numba_type`), so that
one structure can hold another that a second owner (a certificate filter,
say) also holds: both see the same fields. A field may be a compiled
function of a stated signature (:func:`function_type`): a strategy chosen
once, called through a pointer by the one compiled tick.

Reading a field from Python costs about a microsecond (a compiled getter,
made on first use and cached on disk), so Python reads fields where it needs
them, never once per tick on a fast path. With ``NUMBA_DISABLE_JIT=1`` an
instance is a plain :class:`types.SimpleNamespace` with the same fields.
"""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np
from numba import config, njit, types
from numba.core.errors import NumbaExperimentalFeatureWarning
from numba.core.extending import intrinsic
from numba.experimental import structref
from numba.typed import List

# function fields (first-class functions) are an experimental Numba feature, used here deliberately: the warning
# would be printed at every first compile of a structure that holds one
warnings.filterwarnings("ignore", message="First-class function type feature is experimental",
                        category=NumbaExperimentalFeatureWarning)

F1, F2, F3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
I1, I2 = types.int64[::1], types.int64[:, ::1]
#: a column-major (Eigen) matrix of Pinocchio's workspace
F2F = types.Array(types.float64, 2, "F")


@structref.register
class StructType(types.StructRef):
    """The Numba type of every :class:`Structure`."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


def function_type(signature) -> types.FunctionType:
    """The field type of a compiled function with ``signature`` (a Numba signature), called through a pointer; a
    lazily compiled function stored into it is compiled (or loaded from the cache) for that signature then."""
    return types.FunctionType(signature)


@intrinsic
def _store(typingctx, instance, name, value):
    """``instance.<name> = value`` for a literal field name (Numba has no ``setattr``)."""
    if not isinstance(instance, StructType) or not isinstance(name, types.StringLiteral):
        return None
    attr = name.literal_value
    field = instance.field_dict[attr]

    def codegen(context, builder, sig, args):
        inst_type, _, value_type = sig.args
        inst, _, val = args
        data = structref._Utils(context, builder, inst_type).get_data_struct(inst)
        new = context.cast(builder, val, value_type, field)
        context.nrt.incref(builder, field, new)
        context.nrt.decref(builder, field, getattr(data, attr))
        setattr(data, attr, new)
        return context.get_dummy_value()

    return types.void(instance, name, value), codegen


@intrinsic
def _load(typingctx, instance, name):
    """``instance.<name>`` for a literal field name, as a new reference (one incref: Numba's own ``getattr(st,
    name)`` took two, so an array field read from Python was never freed, a whole record a reset)."""
    if not isinstance(instance, StructType) or not isinstance(name, types.StringLiteral):
        return None
    attr = name.literal_value
    field = instance.field_dict[attr]

    def codegen(context, builder, sig, args):
        data = structref._Utils(context, builder, sig.args[0]).get_data_struct(args[0])
        value = getattr(data, attr)
        context.nrt.incref(builder, field, value)
        return value

    return field(instance, name), codegen


_GETTERS: dict = {}
_SETTERS: dict = {}
_CONSTRUCTORS: dict = {}


def _getter(name: str):
    """A compiled ``st -> st.<name>`` for any structure with that field (cached on disk)."""
    get = _GETTERS.get(name)
    if get is None:
        def get(st):
            return _load(st, name)

        get = _GETTERS[name] = njit(cache=True)(get)
    return get


def _setter(numba_type, name: str):
    """A compiled ``(st, value) -> None`` that stores ``value`` into ``st.<name>``; typed by the field (a function
    field takes a compiled function of its signature)."""
    key = (numba_type, name)
    put = _SETTERS.get(key)
    if put is None:
        def put(st, value):
            _store(st, name, value)

        put = _SETTERS[key] = njit(types.void(numba_type, numba_type.field_dict[name]), cache=True)(put)
    return put


class Struct(structref.StructRefProxy):
    """A compiled structure seen from Python: its fields read and written by name (:class:`Structure`)."""

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        if name not in self._type.field_dict:
            raise AttributeError(f"{self._type.name} has no field {name!r}")
        return _getter(name)(self)

    def __setattr__(self, name: str, value) -> None:
        if name.startswith("_"):
            object.__setattr__(self, name, value)
            return
        if name not in self._type.field_dict:
            raise AttributeError(f"{self._type.name} has no field {name!r}")
        _setter(self._type, name)(self, _coerce(name, self._type.field_dict[name], value))

    def __repr__(self) -> str:
        return f"<{self._type.name}: {', '.join(self._type.field_dict)}>"


structref.define_boxing(StructType, Struct)


def _constructor(numba_type, names: tuple):
    """The compiled ``(*values) -> structure`` of ``numba_type``, values in field order."""
    new = _CONSTRUCTORS.get(numba_type)
    if new is None:
        def construct(values):
            st = structref.new(numba_type)
            _store_all(st, values)
            return st

        fields = tuple(numba_type.field_dict[name] for name in names)
        new = _CONSTRUCTORS[numba_type] = njit(numba_type(types.Tuple(fields)), cache=True)(construct)
    return new


@intrinsic
def _store_all(typingctx, instance, values):
    """Every field of ``instance`` from the tuple ``values`` (field order)."""
    if not isinstance(instance, StructType):
        return None

    def codegen(context, builder, sig, args):
        inst_type, values_type = sig.args
        inst, tup = args
        data = structref._Utils(context, builder, inst_type).get_data_struct(inst)
        for i, (attr, field) in enumerate(inst_type._fields):
            new = context.cast(builder, builder.extract_value(tup, i), values_type[i], field)
            context.nrt.incref(builder, field, new)
            context.nrt.decref(builder, field, getattr(data, attr))
            setattr(data, attr, new)
        return context.get_dummy_value()

    return types.void(instance, values), codegen


def _array(name: str, t, v) -> np.ndarray:
    """``v`` as the array type ``t`` wants, the same object when it already is one (shared, not copied)."""
    dtype = np.int64 if t.dtype == types.int64 else np.float64
    a = np.asfortranarray(v, dtype=dtype) if t.layout == "F" else np.ascontiguousarray(v, dtype=dtype)
    if a.ndim != t.ndim:
        raise ValueError(f"{name} must have {t.ndim} dimensions, got shape {a.shape}")
    return a


def _coerce(name: str, t, v):
    """``v`` as field ``name`` of type ``t`` wants it: arrays contiguous of the field's dtype (shared when already
    so), typed lists, booleans, integers, floats; structures and functions as they are."""
    if isinstance(t, types.Array):
        return _array(name, t, v)
    if isinstance(t, types.ListType):
        return v if isinstance(v, List) else typed_list([_array(name, t.item_type, a) for a in v], t)
    if t == types.boolean:
        return bool(v)
    if t == types.int64:
        return int(v)
    if t == types.float64:
        return float(v)
    return v


class Structure:
    """A compiled structure type from one field specification.

    Parameters
    ----------
    name : str
        Its name (in errors and reprs).
    fields : sequence of (str, numba type)
        The fields, in order; a field's type may be another structure's
        :attr:`numba_type` or a :func:`function_type`.

    Examples
    --------
    >>> import numpy as np
    >>> from numba import types
    >>> Counter = Structure("Counter", (("count", types.int64), ("values", F1)))
    >>> c = Counter.new(count=0, values=np.zeros(2))
    >>> c.count = 3
    >>> c.count, c.values.tolist()
    (3, [0.0, 0.0])
    """

    def __init__(self, name: str, fields) -> None:
        self.name = str(name)
        self.fields = tuple((str(f), t) for f, t in fields)
        self.names = tuple(f for f, _ in self.fields)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"{name}: a field is named twice in {self.names}")
        self.numba_type = StructType(list(self.fields))

    def new(self, **values):
        """An instance with every field given (by name); arrays already contiguous and of the right dtype are
        shared with the caller, not copied, so that in-place writes by a compiled tick reach them.

        Raises
        ------
        TypeError
            Naming the missing and the unknown fields.
        """
        missing = [f for f in self.names if f not in values]
        unknown = [f for f in values if f not in self.names]
        if missing or unknown:
            raise TypeError(f"{self.name}: missing fields {missing}, unknown fields {unknown}")
        args = tuple(_coerce(f, t, values[f]) for f, t in self.fields)
        if config.DISABLE_JIT:
            return SimpleNamespace(**dict(zip(self.names, args)))
        return _constructor(self.numba_type, self.names)(args)

    def __repr__(self) -> str:
        return f"Structure({self.name!r}, {list(self.names)})"


@njit(cache=True)
def _matrices():
    return List.empty_list(F2F)


@njit(cache=True)
def _vectors():
    return List.empty_list(F1)


@njit(cache=True)
def _append(items, a):
    items.append(a)


def typed_list(arrays, t) -> list:
    """``arrays`` as a Numba typed list of type ``t`` (``ListType`` of :data:`F2F` or of :data:`F1`; a plain list
    without the JIT). The arrays are shared, not copied. Built by cached compiled functions: the typed list's own
    Python methods would compile at every process start."""
    if config.DISABLE_JIT:
        return list(arrays)
    if t.item_type == F2F:
        out = _matrices()
    elif t.item_type == F1:
        out = _vectors()
    else:
        raise TypeError(f"typed_list: no list of {t.item_type}")
    for a in arrays:
        _append(out, a)
    return out
