"""Records: dataclasses made at a third of their start-up cost.

``dataclasses.dataclass`` compiles each method it writes with its own ``exec``
(``__init__``, ``__repr__``, ``__eq__``, and for a frozen class ``__setattr__``,
``__delattr__`` and ``__hash__``): 0.4-1 ms a class on Python 3.11, about 25 ms of
every command's start-up over the package's classes.  :func:`record` reads the fields
as dataclasses does, and sets them as it sets them (so that ``fields``, ``replace``,
``asdict`` and ``is_dataclass`` work as on any dataclass; a class out of the ordinary
goes to dataclasses itself: :func:`_collect_fields`), compiles ``__init__`` alone (it
runs for every segment and block, so it is written out as dataclasses writes it), and
gives the other methods as functions shared by every record, reading the fields at
call time.  The compiled
``__init__`` code is kept beside the package's bytecode for the next process
(:class:`_CompiledInits`), as Python keeps a module's.

Supported: ``frozen``, defaults, ``field(default=, default_factory=, repr=, compare=,
hash=, init=)``, ``__post_init__``, inheritance between records.  Anything else
(``InitVar``, ``kw_only``, ``order``, ``slots``) is refused where the class is made.
"""
from __future__ import annotations

import dataclasses
import inspect
import marshal
import os
import stat
import sys
import types
from dataclasses import MISSING, FrozenInstanceError
from operator import attrgetter
from typing import Optional

__all__ = ["record"]


class _Factory:
    """The default an ``__init__`` shows for a field made by its default_factory."""

    def __repr__(self) -> str:
        return "<factory>"


_FACTORY = _Factory()


def record(cls=None, /, *, frozen: bool = False):
    """``@record`` or ``@record(frozen=True)``: as ``@dataclass`` (see the module doc)."""
    if cls is None:
        return lambda c: _make(c, frozen)
    return _make(cls, frozen)


def _make(cls, frozen: bool):
    own = dict(cls.__dict__)
    _refuse_unsupported(cls, frozen)
    if not own.get("__doc__"):  # (dataclasses would make one from a signature not yet there)
        cls.__doc__ = "?"
    cls = _collect_fields(cls)
    fields = dataclasses.fields(cls)
    if "__init__" not in own:
        _check_order(fields)  # (refused where the class is made, as dataclasses does)
        cls.__init__ = _lazy_init(cls, fields, frozen)
        cls.__signature__ = _Signature(cls, fields)
    if "__repr__" not in own:
        cls.__repr__ = _repr
    cls.__record_repr__ = tuple(f.name for f in fields if f.repr)
    compared = tuple(f.name for f in fields if f.compare)
    cls.__record_key__ = _key(compared)
    if "__eq__" not in own:
        cls.__eq__ = _eq
    _set_hash(cls, own, fields, frozen)
    if frozen:
        _freeze(cls, own, {f.name for f in fields})
    cls.__record_frozen__ = frozen
    if not own.get("__doc__"):  # dataclasses' own: the signature (inspect: ~0.3 ms)
        cls.__doc__ = cls.__name__ + str(inspect.signature(cls)).replace(" -> None", "")
    return cls


def _as_dataclasses_does(cls):
    """The fields read by dataclasses itself: a class the quick reading leaves to it."""
    return dataclasses.dataclass(cls, init=False, repr=False, eq=False)


#: a class as dataclasses leaves a record with no fields: the parameters every record
#: gets, and whether this Python's dataclasses sets __match_args__
_TEMPLATE = _as_dataclasses_does(type("_Template", (), {"__doc__": "?"}))
#: the quick reading: on the Pythons whose dataclasses it follows (3.14 reads
#: annotations otherwise), else every class goes to dataclasses
_QUICK = sys.version_info[:2] <= (3, 13) and all(
    hasattr(dataclasses, name) for name in ("_FIELD", "_FIELD_CLASSVAR", "_FIELD_INITVAR"))
_KW_ONLY_FIELDS = "kw_only" in dataclasses.Field.__slots__
_MATCH_ARGS = "__match_args__" in _TEMPLATE.__dict__
_REPLACE = _TEMPLATE.__dict__.get("__replace__")


def _collect_fields(cls):
    """The fields, as ``dataclasses.dataclass(cls, init=False, repr=False, eq=False)``
    sets them (``__dataclass_fields__``, ``__dataclass_params__``, ``__match_args__``,
    the class attributes of field() defaults), for a plain class: string annotations
    (``from __future__ import annotations``) that name no ClassVar, InitVar or
    KW_ONLY, hashable defaults, no __slots__, no metaclass.  dataclasses tests each
    string annotation against those three with a regex and module lookups: about half
    of the 60-90 us a record took to make, over the 40-odd a run makes.  Any other
    class goes to dataclasses itself (``tests/package/test_records.py`` checks that the
    two agree on every record of the package)."""
    annotations = cls.__dict__.get("__annotations__", {})
    if not _quick_reading_takes(cls, annotations):
        return _as_dataclasses_does(cls)
    fields = {}
    for base in cls.__mro__[-1:0:-1]:
        fields.update((f.name, f) for f in getattr(base, "__dataclass_fields__", {}).values())
    own = []
    for name, kind in annotations.items():
        default = getattr(cls, name, MISSING)
        f = default if isinstance(default, dataclasses.Field) else dataclasses.field(default=default)
        f.name, f.type, f._field_type = name, kind, dataclasses._FIELD
        if _KW_ONLY_FIELDS and f.kw_only is MISSING:
            f.kw_only = False
        own.append(f)
    for f in own:
        fields[f.name] = f
        if isinstance(getattr(cls, f.name, None), dataclasses.Field):
            if f.default is MISSING:
                delattr(cls, f.name)
            else:
                setattr(cls, f.name, f.default)
    cls.__dataclass_params__ = _TEMPLATE.__dataclass_params__
    cls.__dataclass_fields__ = fields
    if _REPLACE is not None and "__replace__" not in cls.__dict__:  # (3.13: copy.replace)
        cls.__replace__ = _REPLACE
    if _MATCH_ARGS and "__match_args__" not in cls.__dict__:
        cls.__match_args__ = tuple(f.name for f in fields.values() if f._field_type is
                                   dataclasses._FIELD and f.init and not getattr(f, "kw_only", False))
    return cls


def _quick_reading_takes(cls, annotations: dict) -> bool:
    if not _QUICK or type(cls) is not type or "__slots__" in cls.__dict__:
        return False
    for base in cls.__mro__[1:-1]:  # (bases: records, or plain classes with no fields)
        found = base.__dict__.get("__dataclass_fields__")
        if found is None:
            if "__annotations__" in base.__dict__ or "__slots__" in base.__dict__:
                return False
        elif any(f._field_type is not dataclasses._FIELD for f in found.values()):
            return False
    for name, value in cls.__dict__.items():
        if isinstance(value, dataclasses.Field) and name not in annotations:
            return False  # (dataclasses' error: a field with no annotation)
    for name, kind in annotations.items():
        if not isinstance(kind, str) or any(w in kind for w in ("ClassVar", "InitVar", "KW_ONLY")):
            return False
        default = getattr(cls, name, MISSING)
        if isinstance(default, dataclasses.Field):
            default = default.default
        if default is not MISSING and (type(default).__hash__ is None
                                       or isinstance(default, (list, dict, set))):
            return False  # (dataclasses' error: a mutable default)
    return True


def _refuse_unsupported(cls, frozen: bool) -> None:
    for base in cls.__mro__[1:]:
        if "__record_frozen__" in base.__dict__ and base.__record_frozen__ != frozen:
            raise TypeError(f"{cls.__qualname__}: a {'frozen' if frozen else 'mutable'} record "
                            f"cannot inherit from the {'mutable' if frozen else 'frozen'} "
                            f"{base.__qualname__}")
        if dataclasses.is_dataclass(base) and "__record_frozen__" not in base.__dict__:
            raise TypeError(f"{cls.__qualname__}: a record inherits from records only, "
                            f"not from the dataclass {base.__qualname__}")
    for name, kind in cls.__dict__.get("__annotations__", {}).items():
        text = kind if isinstance(kind, str) else repr(kind)
        if "InitVar" in text or "KW_ONLY" in text:
            raise TypeError(f"{cls.__qualname__}.{name}: records have no InitVar or KW_ONLY")
    if frozen and ("__setattr__" in cls.__dict__ or "__delattr__" in cls.__dict__):
        raise TypeError(f"{cls.__qualname__}: a frozen record defines no __setattr__ or __delattr__")


def _init(cls, fields, frozen: bool):
    """``__init__``, written out as dataclasses writes it: one assignment a field."""
    names = {"__record_cls__": cls, "__record_factory__": _FACTORY,
             "__record_set__": object.__setattr__}
    params, body = ["self"], []  # (the defaults' order checked where the class is made)
    for f in fields:
        if f.init:
            if f.default is not MISSING:
                names[f"__default_{f.name}__"] = f.default
                params.append(f"{f.name}=__default_{f.name}__")
            elif f.default_factory is not MISSING:
                params.append(f"{f.name}=__record_factory__")
            else:
                params.append(f.name)
        if f.default_factory is not MISSING:
            names[f"__factory_{f.name}__"] = f.default_factory
            value = (f"__factory_{f.name}__() if {f.name} is __record_factory__ else {f.name}"
                     if f.init else f"__factory_{f.name}__()")
        elif f.init:
            value = f.name
        elif f.default is not MISSING:
            names[f"__default_{f.name}__"] = f.default
            value = f"__default_{f.name}__"
        else:
            continue
        body.append(f"__record_set__(self, {f.name!r}, {value})" if frozen
                    else f"self.{f.name} = {value}")
    if hasattr(cls, "__post_init__"):
        body.append("self.__post_init__()")
    source = (f"def __init__({', '.join(params)}):\n    "
              + ("\n    ".join(body) if body else "pass") + "\n")
    exec(COMPILED.code(source), names)
    init = names["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__module__ = cls.__module__
    init.__annotations__ = {**{f.name: f.type for f in fields if f.init}, "return": None}
    return init


class _CompiledInits:
    """The compiled code of the ``__init__`` sources (their ``def``), kept between
    processes beside the package's bytecode, as Python keeps a module's: compiling one
    takes 50-150 us, some 40 of them 3-6 ms of every command's start-up; loading them
    all takes a few.  Looked up by the exact source, so a record that changes misses
    and is compiled again; a file that cannot be read (missing, another interpreter's,
    damaged) is as none, and one that cannot be written is not (nor under
    PYTHONDONTWRITEBYTECODE, -B): records then compile as they did without it."""

    #: entries kept at most (the newest): the file stays small as records change
    KEEP = 512
    #: a file larger than this is not read (512 entries are well under 1 MB)
    MAX_BYTES = 8 << 20

    def __init__(self, path: Optional[str]):
        self.path = path  # (None: nothing read or written)
        self.codes = None   # {source: code}, read when first asked
        self.added = False

    def code(self, source: str) -> types.CodeType:
        if self.codes is None:
            self.codes = self._read()
        code = self.codes.get(source)
        if code is None:
            code = compile(source, "<string>", "exec")
            self.codes[source] = code
            if not self.added and not sys.dont_write_bytecode:
                import atexit  # (a process that compiles nothing new writes nothing)
                atexit.register(self.write)
            self.added = True
        return code

    def _read(self) -> dict:
        if self.path is None:
            return {}
        try:
            # (not blocking on a FIFO, nor reading a device: a regular file or none)
            fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)
            with open(fd, "rb") as fh:
                if not stat.S_ISREG(os.fstat(fd).st_mode):
                    return {}
                data = fh.read(self.MAX_BYTES + 1)
            if len(data) > self.MAX_BYTES:
                return {}  # (not one this class wrote: KEEP entries are far less)
            version, codes = marshal.loads(data)
        except (OSError, ValueError, EOFError, TypeError):
            return {}
        if version != sys.version or not isinstance(codes, dict) or not all(
                isinstance(k, str) and isinstance(v, types.CodeType) for k, v in codes.items()):
            return {}
        return codes

    def write(self) -> None:
        """The entries (the newest KEEP) to the file, whole or not at all."""
        if not self.added or sys.dont_write_bytecode or self.path is None:
            return
        kept = dict(list(self.codes.items())[-self.KEEP:])
        part = f"{self.path}.{os.getpid()}.part"
        try:
            os.makedirs(os.path.dirname(self.path), exist_ok=True)
            with open(part, "wb") as fh:
                fh.write(marshal.dumps((sys.version, kept)))
            os.replace(part, self.path)
        except (OSError, ValueError):
            try:
                os.unlink(part)
            except OSError:
                pass
        self.added = False


def _beside_the_bytecode() -> Optional[str]:
    tag = sys.implementation.cache_tag  # (None: this Python caches no bytecode)
    if tag is None:
        return None
    here = os.path.dirname(os.path.abspath(__file__))
    # where Python puts this folder's .pyc files: its __pycache__, or the same path
    # under PYTHONPYCACHEPREFIX
    prefix = sys.pycache_prefix
    folder = os.path.join(prefix, here.lstrip(os.sep)) if prefix else os.path.join(here, "__pycache__")
    return os.path.join(folder, f"records-inits.{tag}.bin")


#: the package's: beside records.py's own bytecode
COMPILED = _CompiledInits(_beside_the_bytecode())


def _check_order(fields) -> None:
    defaulted = False
    for f in fields:
        if f.init:
            has_default = f.default is not MISSING or f.default_factory is not MISSING
            if defaulted and not has_default:
                raise TypeError(f"non-default argument {f.name!r} follows default argument")
            defaulted = defaulted or has_default


def _lazy_init(cls, fields, frozen: bool):
    """``__init__`` compiled the first time the class is made an instance of (half of
    the package's records are not, in a run: their compiling is start-up saved), then
    in its place."""
    def __init__(self, *args, **kwargs):
        init = _init(cls, fields, frozen)
        if cls.__dict__.get("__init__") is __init__:
            cls.__init__ = init
        init(self, *args, **kwargs)
    __init__.__qualname__ = f"{cls.__qualname__}.__init__"
    __init__.__module__ = cls.__module__
    return __init__


class _Signature:
    """A record's ``__signature__``, as inspect.signature gives it for the ``__init__``
    dataclasses writes (its fields in __init__, their defaults, ``-> None``), made when
    asked for: the lazy __init__'s own would be ``(*args, **kwargs)``.  A subclass with
    an __init__ of its own has its own (inspect, on AttributeError, looks at it)."""

    def __init__(self, cls, fields):
        self.cls, self.fields, self.made = cls, fields, None

    def __get__(self, instance, owner=None):
        owner = owner if owner is not None else type(instance)
        if owner is not self.cls and "__init__" in owner.__dict__:
            raise AttributeError("__signature__")
        if self.made is None:
            P = inspect.Parameter
            params = [P(f.name, P.POSITIONAL_OR_KEYWORD, annotation=f.type,
                        default=(f.default if f.default is not MISSING else
                                 _FACTORY if f.default_factory is not MISSING else P.empty))
                      for f in self.fields if f.init]
            self.made = inspect.Signature(params, return_annotation=None)
        return self.made


def _key(names: tuple):
    """The compared fields as a tuple, as dataclasses' ``__eq__`` builds it."""
    if len(names) >= 2:
        return attrgetter(*names)
    if len(names) == 1:
        one = attrgetter(names[0])
        return lambda self: (one(self),)
    return lambda self: ()


def _repr(self) -> str:
    cls = self.__class__
    return (f"{cls.__qualname__}("
            + ", ".join(f"{n}={getattr(self, n)!r}" for n in cls.__record_repr__) + ")")


def _eq(self, other):
    if other.__class__ is self.__class__:
        key = self.__class__.__record_key__
        return key(self) == key(other)
    return NotImplemented


def _set_hash(cls, own: dict, fields, frozen: bool) -> None:
    """dataclasses' rule for eq=True: a frozen record hashes its fields, a mutable one
    is unhashable, unless the class writes its own ``__hash__``."""
    explicit = "__hash__" in own and not (own["__hash__"] is None and "__eq__" in own)
    if explicit:
        return
    if frozen:
        key = _key(tuple(f.name for f in fields
                         if (f.compare if f.hash is None else f.hash)))
        cls.__hash__ = lambda self: hash(key(self))
    else:
        cls.__hash__ = None


def _freeze(cls, own: dict, names: set) -> None:
    def __setattr__(self, name, value):
        if type(self) is cls or name in names:
            raise FrozenInstanceError(f"cannot assign to field {name!r}")
        super(cls, self).__setattr__(name, value)

    def __delattr__(self, name):
        if type(self) is cls or name in names:
            raise FrozenInstanceError(f"cannot delete field {name!r}")
        super(cls, self).__delattr__(name)

    cls.__setattr__ = __setattr__
    cls.__delattr__ = __delattr__
