"""deltakins.records.record against dataclasses.dataclass: the same class from the same
body, compared in everything a caller can see (the signature, repr, equality, hashing,
freezing, fields, replace, asdict, match args, the docstring)."""
from __future__ import annotations

import ast
import dataclasses
import inspect
import os
import pathlib
import textwrap
import typing  # (test_classes_the_quick_reading_leaves_to_dataclasses: its ClassVar)

import pytest
from hypothesis import given, settings, strategies as st

from deltakins.records import record

SRC = pathlib.Path(__file__).resolve().parents[2] / "src" / "deltakins"


def twins(body: str, frozen: bool, base: str = ""):
    """(the dataclass, the record) of one class body; ``base``: a body defining a base
    class ``Base`` decorated the same way."""
    made = []
    for dec in (dataclasses.dataclass(frozen=frozen), record(frozen=frozen)):
        ns = {"DEC": dec, "field": dataclasses.field, "__name__": __name__}
        exec(textwrap.dedent(base) + textwrap.dedent(body), ns)
        made.append(ns["C"])
    return made


def outcome(fn):
    """What a call gives: its value's repr, or the exception's type and message."""
    try:
        value = fn()
    except Exception as exc:  # noqa: BLE001 - the exception is what is compared
        return ("raises", type(exc).__name__, str(exc))
    return ("value", repr(value))


def assert_alike(dc, rc, args_list):
    assert str(inspect.signature(dc)) == str(inspect.signature(rc))
    assert dc.__doc__ == rc.__doc__
    assert dc.__match_args__ == rc.__match_args__
    assert [f.name for f in dataclasses.fields(dc)] == [f.name for f in dataclasses.fields(rc)]
    assert dataclasses.is_dataclass(rc)
    made = []
    for args in args_list:
        a, b = outcome(lambda: dc(*args)), outcome(lambda: rc(*args))
        assert a == b, args
        if a[0] == "value":
            made.append((dc(*args), rc(*args), args))
    for d1, r1, args in made:
        assert repr(d1) == repr(r1)
        assert outcome(lambda: hash(d1))[0] == outcome(lambda: hash(r1))[0]
        if outcome(lambda: hash(d1))[0] == "value":
            assert hash(d1) == hash(d1.__class__(*args)) and hash(r1) == hash(
                r1.__class__(*args))
        assert dataclasses.asdict(d1) == dataclasses.asdict(r1)
        for d2, r2, _ in made:
            assert (d1 == d2) == (r1 == r2)
            assert (d1 != d2) == (r1 != r2)
        assert (d1 == 3) == (r1 == 3)
        for f in dataclasses.fields(dc):
            d, r = dc(*args), rc(*args)
            assert outcome(lambda: setattr(d, f.name, 7)) == outcome(lambda: setattr(r, f.name, 7))
            assert outcome(lambda: repr(d)) == outcome(lambda: repr(r))
            assert outcome(lambda: delattr(d, f.name)) == outcome(lambda: delattr(r, f.name))
        d, r = dc(*args), rc(*args)
        assert outcome(lambda: setattr(d, "other", 1)) == outcome(lambda: setattr(r, "other", 1))


BODIES = [
    ("plain", '''
    @DEC
    class C:
        """A class."""
        a: int
        b: float = 2.5
        c: list = field(default_factory=list)
    ''', [(1,), (1, 3.0), (1, 3.0, [4]), (), (1, 2, 3, 4)]),
    ("flags", '''
    @DEC
    class C:
        """Fields out of repr, out of comparison, out of __init__, out of the hash."""
        a: int
        b: int = field(default=0, repr=False)
        c: int = field(default=0, compare=False)
        d: int = field(default=9, init=False)
        e: dict = field(default_factory=dict, init=False)
        f: int = field(default=1, hash=False)
    ''', [(1,), (1, 2), (1, 2, 3), (1, 2, 4), (2, 0, 0, 1), (1, 0, 0, 5)]),
    ("post_init", '''
    @DEC
    class C:
        """__post_init__ sees the fields."""
        a: int
        b: int = 0
        def __post_init__(self):
            object.__setattr__(self, "sum", self.a + self.b)
            if self.a < 0:
                raise ValueError("a < 0")
    ''', [(1,), (1, 2), (-1,)]),
    ("own methods", '''
    @DEC
    class C:
        """It writes its own repr, eq and hash."""
        a: int
        def __repr__(self):
            return "mine"
        def __eq__(self, other):
            return True
        def __hash__(self):
            return 5
    ''', [(1,), (2,)]),
    ("own eq, no hash", '''
    @DEC
    class C:
        """Its own eq and no hash: unhashable, frozen or not."""
        a: int
        def __eq__(self, other):
            return isinstance(other, C)
    ''', [(1,), (2,)]),
    ("no doc", '''
    @DEC
    class C:
        a: int
        b: str = "x"
    ''', [(1,), (1, "y")]),
    ("empty", '''
    @DEC
    class C:
        """No fields."""
    ''', [(), (1,)]),
    ("one field", '''
    @DEC
    class C:
        """One field: compared and hashed as a 1-tuple."""
        a: object
    ''', [(1,), (1.0,), (float("nan"),), ((1, 2),)]),
]


@pytest.mark.parametrize("frozen", [False, True])
@pytest.mark.parametrize("name,body,args", BODIES, ids=[b[0] for b in BODIES])
def test_a_record_is_its_dataclass(name, body, args, frozen):
    dc, rc = twins(body, frozen)
    assert_alike(dc, rc, args)


@pytest.mark.parametrize("frozen", [False, True])
def test_inheritance_between_records(frozen):
    base = '''
    @DEC
    class Base:
        """The base."""
        a: int
        b: int = 1
    '''
    body = '''
    @DEC
    class C(Base):
        """Adds a field and replaces a default."""
        c: int = 3
        b: int = 2
    '''
    dc, rc = twins(body, frozen, base)
    assert_alike(dc, rc, [(1,), (1, 5), (1, 5, 6), ()])
    d, r = dc(1), rc(1)
    assert repr(dataclasses.replace(d, c=9)) == repr(dataclasses.replace(r, c=9))


def test_a_plain_subclass_keeps_the_records_methods():
    for dec in (dataclasses.dataclass(frozen=True), record(frozen=True)):
        @dec
        class P:
            """P."""
            a: int

        class Q(P):
            pass

        q = Q(1)
        assert repr(q) == "test_a_plain_subclass_keeps_the_records_methods.<locals>.Q(a=1)"
        assert q != P(1)
        q.other = 2  # a plain subclass may add attributes, not assign fields
        with pytest.raises(dataclasses.FrozenInstanceError):
            q.a = 2


@pytest.mark.parametrize("body,message", [
    ('''
    @DEC
    class C:
        """A field without a default after one with."""
        a: int = 0
        b: int
    ''', "non-default argument 'b' follows default argument"),
])
def test_refused_as_dataclasses_refuses(body, message):
    for dec in (dataclasses.dataclass, record):
        with pytest.raises(TypeError, match=message):
            exec(textwrap.dedent(body), {"DEC": dec, "field": dataclasses.field,
                                         "__name__": __name__})


@pytest.mark.parametrize("body", [
    '''
    from dataclasses import InitVar
    @record
    class C:
        a: InitVar[int]
    ''',
    '''
    from dataclasses import KW_ONLY
    @record
    class C:
        a: int
        _: KW_ONLY
        b: int = 0
    ''',
    '''
    @dataclasses.dataclass
    class B:
        a: int
    @record
    class C(B):
        b: int = 0
    ''',
    '''
    @record
    class B:
        a: int
    @record(frozen=True)
    class C(B):
        b: int = 0
    ''',
    '''
    @record(frozen=True)
    class C:
        a: int
        def __setattr__(self, name, value):
            pass
    ''',
])
def test_what_records_do_not_have_is_refused(body):
    with pytest.raises(TypeError):
        exec(textwrap.dedent(body), {"record": record, "dataclasses": dataclasses,
                                     "__name__": __name__})


KINDS = st.sampled_from(["plain", "default", "factory"])
FIELD = st.tuples(KINDS, st.booleans(), st.booleans(), st.booleans())  # repr, compare, init


@settings(max_examples=60, deadline=None)
@given(specs=st.lists(FIELD, max_size=6), frozen=st.booleans(),
       values=st.lists(st.lists(st.integers(-3, 3), max_size=7), min_size=1, max_size=4))
def test_random_records_are_their_dataclasses(specs, frozen, values):
    lines = []
    for i, (kind, in_repr, compared, init) in enumerate(specs):
        if kind == "plain" and not init:
            kind = "default"  # a field out of __init__ needs a value
        default = {"plain": "", "default": "default=i,", "factory": "default_factory=list,"}[kind]
        lines.append(f"    f{i}: object = field({default.replace('i', str(i))} repr={in_repr}, "
                     f"compare={compared}, init={init})")
    body = "@DEC\nclass C:\n    \"\"\"Random.\"\"\"\n" + ("\n".join(lines) or "    pass") + "\n"
    made = []
    for dec in (dataclasses.dataclass(frozen=frozen), record(frozen=frozen)):
        ns = {"DEC": dec, "field": dataclasses.field, "__name__": __name__}
        made.append(outcome(lambda: exec(body, ns)) and ns.get("C"))
    dc, rc = made
    assert (dc is None) == (rc is None)
    if dc is not None:
        assert_alike(dc, rc, [tuple(v) for v in values])


def test_the_package_makes_records_not_dataclasses():
    """Every class of the package is a record, with a docstring: a dataclass would cost
    every command's start-up 0.4-1 ms, a record without a docstring the signature
    dataclasses makes its docstring from (the module doc)."""
    dataclasses_, docless = [], []
    for path in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                for dec in node.decorator_list:
                    name = getattr(dec.func if isinstance(dec, ast.Call) else dec, "id", None) or \
                        getattr(dec.func if isinstance(dec, ast.Call) else dec, "attr", None)
                    where = f"{path.relative_to(SRC)}:{node.lineno} {node.name}"
                    if name == "dataclass":
                        dataclasses_.append(where)
                    if name == "record" and not ast.get_docstring(node):
                        docless.append(where)
    assert dataclasses_ == [] and docless == []


def test_the_package_makes_its_named_tuples_by_call():
    """No class statement on NamedTuple: under ``from __future__ import annotations``
    its class form compiles every field's string annotation into a ForwardRef (about
    0.1 ms a class of every command's start-up); the call form takes the types."""
    found = []
    for path in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and any(
                    getattr(b, "id", getattr(b, "attr", None)) == "NamedTuple" for b in node.bases):
                found.append(f"{path.relative_to(SRC)}:{node.lineno} {node.name}")
    assert found == []


def test_init_is_compiled_when_first_needed_and_the_signature_never_changes():
    """A record's __init__ is compiled at its first instance (half the package's
    records are never made in a run); its signature, asked before or after, is the
    dataclass's; a subclass keeps its own __init__'s signature, or the record's where it
    has none."""
    dc, rc = twins('''
    @DEC
    class C:
        """A class."""
        a: int
        b: float = 2.5
        c: list = field(default_factory=list)
    ''', frozen=False)
    lazy = rc.__dict__["__init__"]
    before = str(inspect.signature(rc))
    assert before == str(inspect.signature(dc))
    assert rc(1).b == 2.5 and rc.__dict__["__init__"] is not lazy  # compiled, in its place
    assert rc(1, 3.0, [4]) == rc(1, 3.0, [4]) and str(inspect.signature(rc)) == before

    class Own(rc):
        def __init__(self, z: str):
            super().__init__(1)

    class Plain(rc):
        pass
    assert str(inspect.signature(Own)) == str(inspect.signature(Own.__init__)).replace("self, ", "")
    assert "z" in str(inspect.signature(Own))
    assert str(inspect.signature(Plain)) == before
    assert Plain(2).a == 2 and Own("z").a == 1


SOURCES = ['''
@record
class C:
    """A class."""
    a: int
    b: float = 2.5
''', '''
@record(frozen=True)
class C:
    """A class."""
    a: int
    b: float = 2.5
    c: str = "x"
''']
CHILD = """
import sys
sys.dont_write_bytecode = {dont_write}
import deltakins.records as records
from deltakins.records import record, COMPILED
COMPILED.path = {path!r}
made = []
records.compile = lambda *a: made.append(1) or compile(*a)  # (records' own, counted)
exec({source!r})
c = C(1)
assert c.a == 1 and c.b == 2.5, c
print(len(made))
"""


def _compiles(tmp_path, source, write=True) -> int:
    """How many __init__s a fresh process compiles to make a C, with the cache at
    tmp_path/inits.bin."""
    import subprocess
    import sys
    code = CHILD.format(dont_write=not write, path=str(tmp_path / "inits.bin"), source=source)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return int(p.stdout)


def test_compiled_inits_are_kept_for_the_next_process(tmp_path):
    # the first process compiles the __init__ and keeps it; the next loads it; a
    # record whose source differs misses, and is kept beside the first
    assert _compiles(tmp_path, SOURCES[0]) == 1
    assert (tmp_path / "inits.bin").stat().st_size > 0
    assert _compiles(tmp_path, SOURCES[0]) == 0
    assert _compiles(tmp_path, SOURCES[1]) == 1
    assert _compiles(tmp_path, SOURCES[1]) == 0 == _compiles(tmp_path, SOURCES[0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["inits.bin"]  # (no .part left)


@pytest.mark.parametrize("damage", [b"", b"\x00garbage", "marshal of another kind", "truncated",
                                    "another Python", "a directory", "too large", "a FIFO",
                                    "/dev/zero"])
def test_a_damaged_or_foreign_cache_is_as_none(tmp_path, damage):
    import marshal
    import sys
    path = tmp_path / "inits.bin"
    _compiles(tmp_path, SOURCES[0])
    good = path.read_bytes()
    if damage == "marshal of another kind":
        path.write_bytes(marshal.dumps((sys.version, {"def f(): pass": 3})))
    elif damage == "truncated":
        path.write_bytes(good[:len(good) // 2])
    elif damage == "another Python":
        version, codes = marshal.loads(good)
        path.write_bytes(marshal.dumps(("2.7.18 (an older one)", codes)))
    elif damage == "too large":  # (a valid one, padded past what is read)
        path.write_bytes(good + b"\0" * (9 << 20))
    elif damage == "a directory":
        path.unlink()
        path.mkdir()
    elif damage == "a FIFO":  # (not waited on: the process ends, in the timeout)
        path.unlink()
        os.mkfifo(path)
    elif damage == "/dev/zero":
        path.unlink()
        path.symlink_to("/dev/zero")
    else:
        path.write_bytes(damage)
    assert _compiles(tmp_path, SOURCES[0]) == 1  # compiled, as without a cache
    if damage != "a directory":  # (and written whole again where it can be: in place of
        # a FIFO or a link, a file)
        assert _compiles(tmp_path, SOURCES[0]) == 0


def test_no_cache_is_written_without_bytecode_writing(tmp_path):
    # PYTHONDONTWRITEBYTECODE / -B: records compile as they did, and write nothing
    assert _compiles(tmp_path, SOURCES[0], write=False) == 1
    assert list(tmp_path.iterdir()) == []
    assert _compiles(tmp_path, SOURCES[0], write=False) == 1


#: what the quick reading and dataclasses' are compared on: the fields with all their
#: settings, the parameters, __match_args__, the class attributes and their order
DESCRIBE_CLASS = r"""
import re
def _describe(cls):
    at = lambda v: re.sub(r" at 0x[0-9a-f]+", "", repr(v))
    return [[at(f) for f in cls.__dataclass_fields__.values()],
            repr(cls.__dataclass_params__), list(getattr(cls, "__match_args__", ["-"])),
            list(cls.__dict__), {n: at(cls.__dict__.get(n, "<none>")) for n in cls.__dataclass_fields__}]
"""
exec(DESCRIBE_CLASS)  # (_describe, here as in the subprocess)

DESCRIBE = DESCRIBE_CLASS + r"""
import importlib, json, pkgutil, sys
import deltakins, deltakins.records as records
if sys.argv[1] == "dataclasses":
    records._collect_fields = records._as_dataclasses_does
found = {}
for info in pkgutil.walk_packages(deltakins.__path__, "deltakins."):
    if info.name.endswith(("__main__", "_build_ffi")):
        continue
    try:
        module = importlib.import_module(info.name)
    except ImportError:  # (an extra this environment does not have)
        continue
    for cls in list(vars(module).values()):
        if isinstance(cls, type) and "__record_frozen__" in cls.__dict__ and cls.__module__ == info.name:
            found[f"{cls.__module__}.{cls.__qualname__}"] = _describe(cls)
print(json.dumps(found))
"""


def test_the_quick_field_reading_is_dataclasses_on_every_record_of_the_package():
    """records reads a plain class's fields itself, not through dataclasses (half of
    a record's cost to make): on every record of the package, what it sets (the
    fields with all their settings, the parameters, __match_args__, the class
    attributes and their order) is what dataclasses sets."""
    import json
    import subprocess
    import sys

    def described(how):
        out = subprocess.run([sys.executable, "-c", DESCRIBE, how], capture_output=True,
                             text=True, check=True).stdout
        return json.loads(out)

    quick, theirs = described("quick"), described("dataclasses")
    assert len(quick) >= 60  # (the package's records, all of them imported)
    assert quick == theirs


def test_classes_the_quick_reading_leaves_to_dataclasses():
    """ClassVar, a mutable default and a field without annotation: dataclasses' own
    reading, its results and its errors."""
    # (a string annotation: dataclasses finds typing in the class's module, this one)
    ns = {"record": record, "field": dataclasses.field, "__name__": __name__}
    assert typing.ClassVar
    exec(textwrap.dedent('''
        @record
        class C:
            """A ClassVar is no field."""
            a: int
            k: typing.ClassVar[int] = 3
    '''), ns)
    assert [f.name for f in dataclasses.fields(ns["C"])] == ["a"] and ns["C"].k == 3
    for body, message in [("a: list = []", "mutable default"),
                          ("a = field(default=1)", "is a field but has no type annotation")]:
        with pytest.raises((ValueError, TypeError), match=message):
            exec(f"@record\nclass D:\n    '''d'''\n    {body}\n", dict(ns))


ODD_BODIES = ['''
@DEC
class C:
    """a field's metadata"""
    f: int = field(default=1, hash=False, metadata={"x": 1})
''', '''
@DEC
class B:
    """base"""
    a: int
    b: str = "x"
@DEC
class C(B):
    """a child that gives a base field another default"""
    c: float = 1.0
    b: str = "y"
''', '''
class P:
    x = 3
@DEC
class C(P):
    """a default from a plain base class's attribute"""
    x: int
    y: tuple = (1, 2)
''', '''
@DEC
class C:
    """its own __match_args__"""
    __match_args__ = ("b",)
    a: int
    b: int = 2
''']


@pytest.mark.parametrize("body", [b for _, b, _ in BODIES] + ODD_BODIES)
def test_the_quick_field_reading_is_dataclasses_on_assorted_classes(body):
    """The same, on the bodies above and on some the package's records may not have
    (on this Python: the reading follows each version's dataclasses, 3.9 to 3.13)."""
    import deltakins.records as records

    def described(how):
        ns = {"DEC": how, "field": dataclasses.field, "__name__": __name__}
        exec(textwrap.dedent(body), ns)
        return _describe(ns["C"])

    assert described(records._collect_fields) == described(records._as_dataclasses_does)
