"""The C interface itself: argument checks, status codes, and use from plain C."""
import math
import shutil
import subprocess

import numpy as np
import pytest
from support import ROOT
from support.robots import WILLIAMS

import deltakins as dk
from deltakins._kins import ffi, lib


def model(**geo):
    m = ffi.new("dk_model *")
    g = dict(dk.DEFAULT_GEOMETRY, **geo)
    assert lib.dk_model_nominal(m, g["R"], g["r"], g["l1"], g["l2"], g["lE"]) == lib.DK_OK
    return m


def buf(n, ctype="double"):
    return ffi.new(f"{ctype}[]", max(n, 1))


def test_bad_arguments_are_refused_not_crashes():
    m = model()
    xyz, out, st = buf(3), buf(3), buf(1, "int32_t")
    bad = -lib.DK_BAD_ARGUMENT
    for fn in (lib.dk_inverse, lib.dk_forward):
        assert fn(ffi.NULL, 1, xyz, out, st, 0) == bad
        assert fn(m, -1, xyz, out, st, 0) == bad
        assert fn(m, 1, ffi.NULL, out, st, 0) == bad
        assert fn(m, 1, xyz, ffi.NULL, st, 0) == bad
        assert fn(m, 1, xyz, out, st, 2) == bad
        assert fn(m, 0, ffi.NULL, ffi.NULL, ffi.NULL, 0) == 0  # nothing to do is fine
    assert lib.dk_jacobian(m, 1, ffi.NULL, 0, ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL) == bad
    assert lib.dk_singularity(m, 1, xyz, 0, 1.5, ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL) == bad
    assert lib.dk_singularity(m, 1, xyz, 0, math.nan, ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL) == bad
    assert lib.dk_passive(m, 1, xyz, 7, ffi.NULL, ffi.NULL, ffi.NULL) == bad
    assert lib.dk_model_init(ffi.NULL, ffi.NULL, 0.0) == lib.DK_BAD_ARGUMENT
    assert lib.dk_chain_nominal(ffi.new("dk_chain_params *"), 3, 1, 1, 1, 1) == lib.DK_BAD_ARGUMENT
    assert lib.dk_inverse1(m, 0, 0, -900, ffi.NULL, 0) == lib.DK_BAD_ARGUMENT


def test_every_output_may_be_null():
    m = model()
    xyz = ffi.new("double[3]", [0.0, 0.0, -900.0])
    assert lib.dk_inverse(m, 1, xyz, buf(3), ffi.NULL, 0) == 0
    assert lib.dk_jacobian(m, 1, xyz, 0, ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL) == 0
    assert lib.dk_singularity(m, 1, xyz, 0, 1e-6, ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL, ffi.NULL) == 0
    assert lib.dk_passive(m, 1, xyz, 0, ffi.NULL, ffi.NULL, ffi.NULL) == 0


@pytest.mark.parametrize("field,value", [("l1", 0.0), ("l2", -1.0), ("base_radius", math.inf),
                                         ("axis_tilt", 90.0), ("theta_offset", math.nan),
                                         ("platform_radius", -0.5), ("base_angle", 1e6),
                                         ("l2", 1e10)])
def test_bad_geometry_leaves_a_zeroed_model(field, value):
    params = ffi.new("dk_chain_params[3]")
    for i in range(3):
        lib.dk_chain_nominal(params + i, i, 163.7, 43.9, 524.0, 1244.0)
    setattr(params[1], field, value)
    m = ffi.new("dk_model *")
    assert lib.dk_model_init(m, params, 0.0) == lib.DK_BAD_GEOMETRY
    assert m.chain[0].l1 == 0.0 and m.lE == 0.0
    # a zeroed model is refused nowhere but reaches nothing: no garbage either way
    out, st = buf(3), buf(1, "int32_t")
    lib.dk_inverse(m, 1, ffi.new("double[3]", [0, 0, -900]), out, st, 0)
    assert st[0] != 0 or all(math.isfinite(out[i]) for i in range(3))


def test_status_codes_and_messages():
    assert ffi.string(lib.dk_status_message(lib.DK_OK)) == b"ok"
    for code in (1, 2, 3, 4, 5, 6):
        assert len(ffi.string(lib.dk_status_message(code))) > 5
    msg = ffi.string(lib.dk_status_message(lib.DK_UNREACHABLE | (3 << lib.DK_CHAIN_SHIFT)))
    assert b"workspace" in msg
    assert ffi.string(lib.dk_status_message(99)) == b"unknown status"


def test_block_boundaries_do_not_matter(rng):
    """The core works in blocks of points; sizes around the block size give the same
    answers as one point at a time."""
    robot = dk.Delta()
    for n in (1, 255, 256, 257, 511, 513, 1000):
        theta = rng.uniform(-10, 50, (n, 3))
        batch = robot.forward(theta)
        single = np.array([robot.forward(list(t)) for t in theta])
        assert np.array_equal(batch, single)


def test_math_kernels_atan2_against_extended_precision(rng):
    n = 200000
    y = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, n)
    x = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, n)
    y[:8] = [0.0, 0.0, 1.0, -1.0, 0.0, -0.0, 3.0, -3.0]
    x[:8] = [0.0, 1.0, 0.0, 0.0, -1.0, -1.0, 3.0, -3.0]
    out = np.empty(n)
    assert lib.dk_atan2_batch(n, ffi.from_buffer("double[]", y), ffi.from_buffer("double[]", x),
                              ffi.from_buffer("double[]", out)) == 0
    exact = np.arctan2(y.astype(np.longdouble), x.astype(np.longdouble))
    err = np.abs(out - exact) / np.spacing(np.abs(exact.astype(float)) + 1e-300)
    # within 2 ulp (the pi/4 fold adds a rounding; libm's is within 1), 1 ulp almost always
    extended = np.finfo(np.longdouble).eps < np.finfo(float).eps
    assert err[8:].max() <= (2.1 if extended else 3.0)
    assert np.percentile(err[8:], 99) <= (1.0 if extended else 2.0)
    assert np.array_equal(out[:6], [0.0, 0.0, math.pi / 2, -math.pi / 2, math.pi, math.pi])
    bad = np.array([math.nan, math.inf])
    res = np.empty(2)
    assert lib.dk_atan2_batch(2, ffi.from_buffer("double[]", bad), ffi.from_buffer("double[]", bad),
                              ffi.from_buffer("double[]", res)) == 2
    assert np.isnan(res).all()


def test_math_kernels_sincosd_exact_at_special_angles_and_accurate_elsewhere(rng):
    deg = np.concatenate([np.arange(-720.0, 721.0, 15.0), rng.uniform(-1e4, 1e4, 100000)])
    s, c = np.empty_like(deg), np.empty_like(deg)
    lib.dk_sincosd_batch(len(deg), ffi.from_buffer("double[]", deg),
                         ffi.from_buffer("double[]", s), ffi.from_buffer("double[]", c))
    # multiples of 90 exactly (the reduction is exact in degrees)
    quarter = deg % 90 == 0
    assert np.array_equal(s[quarter], np.round(s[quarter]))
    assert np.array_equal(c[quarter], np.round(c[quarter]))
    # reference: the same exact reduction to [-45, 45] deg (deg - 90 q is representable),
    # then extended precision; reducing in radians would make the reference the
    # inaccurate one near the zeros
    extended = np.finfo(np.longdouble).eps < np.finfo(float).eps
    pi = np.longdouble("3.14159265358979323846264338327950288") if extended else np.pi
    q = np.floor(deg / 90.0 + 0.5)
    rad = (deg - 90.0 * q).astype(np.longdouble) * pi / 180
    rs, rc = np.sin(rad), np.cos(rad)
    quad = (q % 4).astype(int)
    ref_s = np.choose(quad, [rs, rc, -rs, -rc])
    ref_c = np.choose(quad, [rc, -rs, -rc, rs])
    for got, ref in ((s, ref_s), (c, ref_c)):
        ulp = np.spacing(np.abs(ref.astype(float)) + 1e-300)
        assert (np.abs(got - ref) / ulp).max() <= (1.0 if extended else 3.0)


def test_nominal_model_places_chains_exactly():
    """Multiples of 30 deg use exact sines, so chain 1 sits at R (-1/2, sqrt(3)/2)."""
    m = model(R=200.0)
    assert (m.chain[1].base[0], m.chain[1].base[1]) == (-100.0, 200.0 * (math.sqrt(3) / 2))
    assert m.chain[2].e1[0] == -0.5 and m.chain[0].e2[2] == 1.0 and m.chain[1].e1[2] == 0.0


def test_every_c_file_is_in_one_extension():
    """csrc/ by subsystem: each C file of the core is compiled into exactly one of the
    extensions (deltakins._kins, _gcode, _planner, _hal), each header it lists exists,
    and the LinuxCNC module builds from the kinematics' own sources."""
    from deltakins import _csources

    listed = [s for e in _csources.EXTENSIONS.values() for s in e["sources"]]
    on_disk = sorted(str(p.relative_to(ROOT / "csrc")) for p in (ROOT / "csrc").rglob("*.c")
                     if p.parent.name != "linuxcnc")
    assert sorted(listed) == on_disk
    for e in _csources.EXTENSIONS.values():
        assert all((ROOT / "csrc" / h).is_file() for h in e["headers"])
    assert set(_csources.KINEMATICS_SOURCES) <= set(_csources.EXTENSIONS["_kins"]["sources"])
    for name in _csources.EXTENSIONS:
        __import__(f"deltakins.{name}")


def test_the_build_fails_on_a_missing_file(monkeypatch):
    import importlib.util

    spec = importlib.util.spec_from_file_location("_build_ffi_check", ROOT / "src/deltakins/_build_ffi.py")
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    monkeypatch.setitem(build._csources.EXTENSIONS, "_kins",
                        {**build._csources.EXTENSIONS["_kins"],
                         "sources": ["kins/dk_nothing.c"]})
    with pytest.raises(FileNotFoundError, match="dk_nothing.c"):
        build.builder("_kins")


def test_standalone_c_program(tmp_path):
    """The core builds and runs from a plain C program: no Python headers, no globals."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    csrc = ROOT / "csrc"
    exe = tmp_path / "standalone"
    # every C file of the core, each subsystem's (the LinuxCNC module's glue needs
    # LinuxCNC's headers: it has its own test)
    sources = [str(p) for p in sorted(csrc.rglob("*.c")) if p.parent.name != "linuxcnc"]
    assert len(sources) >= 14
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-I", str(csrc), str(ROOT / "tests/kins/standalone.c"), *sources, "-lm",
                    "-o", str(exe)], check=True, capture_output=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split("\n")
    inv = out[0].split()
    assert inv[:2] == ["inverse", "0"] and all(abs(float(v) - 20.547278) < 1e-6 for v in inv[2:])
    fwd = out[1].split()
    assert fwd[:2] == ["forward", "0"] and abs(float(fwd[4]) + 1064.4516556) < 1e-6
    assert out[2].startswith("unreachable 1 outside the workspace") and out[2].endswith(" 1")
    # the same answers as through Python
    py = dk.Delta(**WILLIAMS).inverse([0.0, 0.0, -900.0])
    assert abs(float(inv[2]) - py[0]) < 1e-11
    # and no writable global state in any object file
    for src in sources:
        obj = tmp_path / "x.o"
        subprocess.run([cc, "-std=c99", "-O2", "-I", str(csrc), "-c", src, "-o", str(obj)], check=True)
        nm = shutil.which("nm")
        if nm:
            syms = subprocess.run([nm, str(obj)], capture_output=True, text=True).stdout
            kinds = {line.split()[-2] for line in syms.splitlines() if len(line.split()) >= 2}
            assert not kinds & {"B", "b", "D", "d", "C"}, f"{src} has global data: {syms}"


def test_pose_figures_are_inverse_passive_and_singularity_to_the_bit(rng):
    """dk_pose_figures (the check's one pass: each pose solved once) gives what
    dk_inverse, dk_passive and dk_singularity give on their own, to the bit, at points
    in, at the edge of and out of the workspace, NaN among them, over block boundaries;
    and refuses what they refuse."""
    robot = dk.Delta.from_ini(ROOT / "configs" / "sim.ini")
    m, n = robot._model, 1500
    xyz = np.column_stack([rng.uniform(-900, 900, n), rng.uniform(-900, 900, n),
                           rng.uniform(-1900, -300, n)])
    xyz[::97] = np.nan
    buf = lambda a: ffi.from_buffer("int32_t[]" if a.dtype == np.int32 else "double[]", a)
    one = [np.empty((n, 3)), np.empty(n, np.int32), np.empty((n, 3)), np.empty((n, 3)), np.empty(n)]
    bad = lib.dk_pose_figures(m, n, buf(xyz), lib.DK_ELBOW_OUT, *map(buf, one))
    theta, status = np.empty((n, 3)), np.empty(n, np.int32)
    swing, elbow, cond = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    st = np.empty(n, np.int32)
    assert bad == lib.dk_inverse(m, n, buf(xyz), buf(theta), buf(status), lib.DK_ELBOW_OUT) > 0
    lib.dk_passive(m, n, buf(xyz), lib.DK_ELBOW_OUT, buf(swing), buf(elbow), buf(st))
    lib.dk_singularity(m, n, buf(xyz), lib.DK_ELBOW_OUT, 1e-6, ffi.NULL, ffi.NULL, buf(cond),
                       ffi.NULL, buf(st))
    for got, want in zip(one, [theta, status, swing, elbow, cond]):
        np.testing.assert_array_equal(got, want)  # NaN where the others give NaN
    assert lib.dk_pose_figures(m, n, buf(xyz), lib.DK_ELBOW_OUT, *map(buf, one[:4]),
                               ffi.NULL) == bad  # (no conditioning asked)
    for bad_args in ((m, -1, buf(xyz), lib.DK_ELBOW_OUT, *map(buf, one)),
                     (m, n, buf(xyz), 7, *map(buf, one)),
                     (m, n, buf(xyz), lib.DK_ELBOW_OUT, ffi.NULL, *map(buf, one[1:]))):
        assert lib.dk_pose_figures(*bad_args) == -lib.DK_BAD_ARGUMENT
