"""The fast path of ``ReturnMap.evaluate`` against its detailed path.

For the common call (x and u float64 arrays or lists/tuples of floats, flat ground, in range)
``evaluate`` skips the generic validation and packages the stride from Python floats. It must
give exactly the stride of the detailed path (every field, every bit, the same array layout),
never hand out memory of its per-thread buffers, and leave every input it does not recognise to
the detailed path, which gives the specific error. The detailed path is the same map with
``_fast`` off.
"""
import dataclasses
import math

import numpy as np
import pytest

from conftest import DEG, SCOUT2_DOUBLE_STANCE, SCOUT2_MID_FLIGHT, SLIP_STATES
from stridemap import ExtraTouchdownError, NoTouchdownError, PitchOverError, ReturnMap, ToeStubError
from stridemap.solvers.fixedpoint import fixed_touchdown, symmetric
from stridemap.solvers.newton import gauss_newton
from stridemap.solvers.stability import energy_gradient

X2, U2 = SCOUT2_DOUBLE_STANCE[0]


@pytest.fixture(scope="module")
def detailed(scout2, slip):
    """The default maps with the fast path off (same compiled Functions)."""
    maps = {}
    for P in (scout2, slip):
        Q = ReturnMap(P.model, P.params, compiled=P.compiled)
        Q._fast = False
        maps[P.model.name] = Q
    return maps


def _same(a, b, where="stride"):
    """Bit for bit: every field, arrays with their dtype, shape, strides and ownership."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), where
        assert (a.dtype, a.shape, a.strides, a.base is None, a.flags.writeable) == \
               (b.dtype, b.shape, b.strides, b.base is None, b.flags.writeable), where
        assert a.tobytes() == b.tobytes(), where
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (p, q) in enumerate(zip(a, b)):
            _same(p, q, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            _same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, float):
        assert type(b) is float and a.hex() == b.hex(), where
    else:
        assert type(a) is type(b) and a == b, where


CASES = [("scout2", x, u) for x, u in SCOUT2_DOUBLE_STANCE + SCOUT2_MID_FLIGHT] + \
        [("slip", x, u) for x, u in SLIP_STATES]


@pytest.mark.parametrize("jacobian", [True, False])
@pytest.mark.parametrize("name,x,u", CASES)
def test_fast_path_gives_the_detailed_paths_stride(scout2, slip, detailed, name, x, u, jacobian):
    P = {"scout2": scout2, "slip": slip}[name]
    ref = detailed[name].evaluate(np.array(x), np.array(u), jacobian=jacobian)
    xa, ua = np.array(x), np.array(u)
    for xx, uu in ((xa, ua), (list(xa.tolist()), list(ua.tolist())), (tuple(xa.tolist()), tuple(ua.tolist())),
                   (xa.astype(object), ua.astype(object)), (xa.astype(">f8"), ua.astype(">f8")),
                   (np.repeat(xa, 2)[::2], np.repeat(ua, 2)[::2]), ([np.float64(v) for v in xa], list(ua))):
        _same(P.evaluate(xx, uu, jacobian=jacobian), ref)


def test_other_number_types_give_the_same_stride_as_their_float64_values(scout2, slip, detailed):
    x = [0.32, 0, 1.42, 143.75 * DEG]   # an integer entry
    ref = detailed["scout2"].evaluate(np.array(x, float), np.array(U2))
    _same(scout2.evaluate(x, U2), ref)
    _same(scout2.evaluate(np.array(x, float), list(U2)), ref)
    x32, u32 = np.array(x, np.float32), np.array(U2, np.float32)
    _same(scout2.evaluate(x32, u32), detailed["scout2"].evaluate(x32.astype(float), u32.astype(float)))
    ref = detailed["slip"].evaluate(np.array([1.0, 7.0]), np.array([26 * DEG]))
    _same(slip.evaluate(np.array([1, 7]), [26 * DEG]), ref)   # an integer array
    _same(slip.evaluate([1, 7], (26 * DEG,)), ref)


def test_common_calls_take_the_fast_path(monkeypatch):
    """Fails on the code before the fast path: every call went through check_inputs and _stride_from."""
    P = ReturnMap("scout2")

    def forbidden(*a, **k):
        raise AssertionError("the detailed path was taken")
    monkeypatch.setattr(P, "check_inputs", forbidden)
    monkeypatch.setattr(P, "_stride_from", forbidden)
    for x, u in ((np.array(X2), np.array(U2)), (list(X2), list(U2)), (tuple(X2), tuple(U2))):
        assert P.evaluate(x, u).label == "double_stance"
        assert P.evaluate(x, u, jacobian=False).A is None
    assert P.n_evaluations == 6


def test_the_stride_does_not_alias_the_buffers_or_the_input(scout2):
    x, u = np.array(X2), np.array(U2)
    s = scout2.evaluate(x, u)
    keep = {f.name: np.copy(getattr(s, f.name)) for f in dataclasses.fields(s)
            if isinstance(getattr(s, f.name), np.ndarray)}
    buffers = [a for c in scout2._calls() for a in (c.flat, *c.args)]
    for name in keep:
        arr = getattr(s, name)
        assert not any(np.shares_memory(arr, b) for b in buffers), name
        assert not np.shares_memory(arr, x) and not np.shares_memory(arr, u), name
    x[:] = 0.0   # the caller's arrays change, later strides are evaluated elsewhere: s keeps its values
    scout2.evaluate(*SCOUT2_MID_FLIGHT[0])
    scout2.evaluate(*SCOUT2_MID_FLIGHT[1], jacobian=False)
    for name, v in keep.items():
        assert np.array_equal(getattr(s, name), v), name
    s.A[:] = 0.0   # and writing into a stride does not reach the next one
    assert scout2.evaluate(X2, U2).A.any()


PI2 = math.pi / 2
#: Inputs in the fast path's forms (float64 arrays, lists, tuples) that it must hand on to the
#: detailed path: (id, x, u, exception class, message regex).
BAD = [
    ("y nan", [math.nan, 0.0, 1.42, 2.5], U2, ValueError, "apex state y must be finite"),
    ("theta inf", [0.32, math.inf, 1.42, 2.5], U2, ValueError, "apex state theta must be finite"),
    ("xdot -inf", [0.32, 0.0, -math.inf, 2.5], U2, ValueError, "apex state xdot must be finite"),
    ("thetadot nan", [0.32, 0.0, 1.42, math.nan], U2, ValueError, "apex state thetadot must be finite"),
    ("y zero", [0.0, 0.0, 1.42, 2.5], U2, ValueError, "apex height y must be > 0 m, got 0.0"),
    ("y negative", [-0.32, 0.0, 1.42, 2.5], U2, ValueError, "apex height y must be > 0 m"),
    ("theta +90 deg", [0.32, PI2, 1.42, 2.5], U2, ValueError, r"pitch angle theta must be within \(-pi/2, pi/2\)"),
    ("theta -90 deg", [0.32, -PI2, 1.42, 2.5], U2, ValueError, r"pitch angle theta must be within"),
    ("theta 2 rad", [0.32, 2.0, 1.42, 2.5], U2, ValueError, r"pitch angle theta must be within"),
    ("angle +90 deg", X2, [PI2, 0.2], ValueError, "back_touchdown_angle must be a finite angle in .-90°, 90°."),
    ("angle -90 deg", X2, [0.2, -PI2], ValueError, "front_touchdown_angle must be a finite angle"),
    ("angle 100 deg", X2, [100 * DEG, 10 * DEG], ValueError, "back_touchdown_angle must be a finite angle"),
    ("angle nan", X2, [0.2, math.nan], ValueError, "front_touchdown_angle must be a finite angle.*got nan°"),
    ("angle inf", X2, [math.inf, 0.2], ValueError, "back_touchdown_angle must be a finite angle.*got inf°"),
    ("toe stub", [0.30, 0.0, 1.0, 1.0], [5 * DEG, 30 * DEG], ToeStubError, "toe stub.*back hip"),
    ("hip below ground", [0.1, 0.5, 1.0, 1.0], [0.3, 0.3], ValueError, "the back hip is at or below the ground"),
    ("state 2-D", np.reshape(X2, (2, 2)), U2, ValueError, r"must be a 1-D sequence of 4 numbers .*shape \(2, 2\)"),
    ("state column", np.reshape(X2, (4, 1)), U2, ValueError, r"shape \(4, 1\)"),
    ("state too short", X2[:3], U2, ValueError, r"apex state x needs 4 numbers .*got 3"),
    ("state too long", X2 + [0.0], U2, ValueError, r"apex state x needs 4 numbers .*got 5"),
    ("state empty", [], U2, ValueError, r"apex state x needs 4 numbers .*got 0"),
    ("state 0-d", np.array(0.32), U2, ValueError, "got the scalar 0.32"),
    ("state bool entry", [0.32, False, 1.42, 2.5], U2, ValueError, r"False \(bool\) is not a real number"),
    ("state numpy bool entry", [0.32, np.bool_(False), 1.42, 2.5], U2, ValueError, "is not a real number"),
    ("state bool array", np.array([True, False, True, True]), U2, ValueError, r"True \(bool\) is not a real"),
    ("state None entry", [0.32, None, 1.42, 2.5], U2, ValueError, r"None \(NoneType\) is not a real number"),
    ("state string entry", [0.32, "0", 1.42, 2.5], U2, ValueError, r"'0' \(str\) is not a real number"),
    ("state complex array", np.array(X2, complex), U2, ValueError, "is not a real number"),
    ("state huge int", [0.32, 0.0, 10 ** 400, 2.5], U2, ValueError, "must hold finite numbers"),
    ("angles 2-D", X2, np.reshape(U2, (2, 1)), ValueError, r"touchdown angles u must be a 1-D .*shape \(2, 1\)"),
    ("angles too few", X2, U2[:1], ValueError, r"touchdown angles u needs 2 numbers .*got 1"),
    ("angles too many", X2, U2 + [0.1], ValueError, r"touchdown angles u needs 2 numbers .*got 3"),
    ("angles bool entry", X2, [True, 0.2], ValueError, r"True \(bool\) is not a real number"),
    ("angles scalar", X2, 0.3, ValueError, "got the scalar 0.3"),
]


@pytest.mark.parametrize("form", ["list", "tuple", "float64 array"])
@pytest.mark.parametrize("x,u,error,fragment", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_in_the_fast_paths_forms_gets_its_specific_error(scout2, detailed, x, u, error, fragment, form):
    def shaped(v):
        if isinstance(v, np.ndarray) or not isinstance(v, list):
            return v
        if form == "tuple":
            return tuple(v)
        if form == "float64 array" and all(type(e) is float for e in v):
            return np.array(v)
        return v
    x, u = shaped(x), shaped(u)
    n = scout2.n_evaluations
    with pytest.raises(error, match=fragment) as fast:
        scout2.evaluate(x, u)
    with pytest.raises(error) as slow:
        detailed["scout2"].evaluate(x, u)
    assert type(fast.value) is type(slow.value) is error
    assert str(fast.value) == str(slow.value)
    assert scout2.n_evaluations == n   # a refused input is not an evaluation


@pytest.mark.parametrize("call", [
    lambda P: P["scout2"].evaluate([0.3828, 0.0413, 1.2818, 0.8046], [0.38 * DEG, 23.79 * DEG]),
    lambda P: P["scout2"].evaluate(np.array([0.36, 0.01, 2.2, 1000.0]), np.array([22 * DEG, 17 * DEG])),
    lambda P: P["slip"].evaluate([100.0, 2.0], [20 * DEG]),
    lambda P: P["slip"].evaluate(np.array([100.0, 2.0]), np.array([20 * DEG]), jacobian=False),
], ids=["re-touch", "pitch-over", "no touchdown", "no touchdown, map only"])
def test_failed_strides_give_the_detailed_paths_error(scout2, slip, detailed, call):
    with pytest.raises((ExtraTouchdownError, PitchOverError, NoTouchdownError)) as fast:
        call({"scout2": scout2, "slip": slip})
    with pytest.raises(type(fast.value)) as slow:
        call(detailed)
    assert type(fast.value) is type(slow.value)
    assert str(fast.value) == str(slow.value)
    assert fast.value.events == slow.value.events and fast.value.time == slow.value.time


def test_solves_are_the_same_through_the_fast_path(scout2, detailed):
    """fixed_touchdown (Fig. 3.10, with and without a pin) and symmetric: the same iterates and result."""
    u, g = (16 * DEG, 12 * DEG), (0.38, 0.0, 1.4, 120 * DEG)
    a, b = fixed_touchdown(scout2, u, g), fixed_touchdown(detailed["scout2"], u, g)
    _same(a, b)
    E = a.energy + 0.5
    _same(fixed_touchdown(scout2, u, g, pin=("energy", E)), fixed_touchdown(detailed["scout2"], u, g, pin=("energy", E)))
    _same(symmetric(scout2, 0.35, 3.0, 120 * DEG), symmetric(detailed["scout2"], 0.35, 3.0, 120 * DEG))


@pytest.mark.parametrize("name,x", [("scout2", X2), ("scout2", [0.35, -0.1, 3.0, -2.0]), ("slip", [1.0, 7.0])])
def test_apex_energy_through_the_buffer_is_the_models(scout2, slip, name, x):
    P = {"scout2": scout2, "slip": slip}[name]
    x = np.array(x)
    E, g = P.energy_and_gradient(x)
    E0, g0 = P.model.apex_energy(x, P._pv)
    assert E.hex() == E0.hex() and E.hex() == P.energy(x).hex()
    assert g.tobytes() == g0.tobytes() == energy_gradient(P.model, P.params, x).tobytes()


def test_gauss_newton_without_scale_is_unit_scale():
    """scale=None skips the multiplications by one: the same iterates, bit for bit."""
    def f(z):
        r = np.array([z[0] ** 2 + z[1] - 2.0, z[0] - z[1] ** 3, z[0] + z[1] - 2.0])
        return r, np.array([[2 * z[0], 1.0], [1.0, -3 * z[1] ** 2], [1.0, 1.0]]), None
    a, b = gauss_newton(f, [0.3, 2.0]), gauss_newton(f, [0.3, 2.0], scale=np.ones(2))
    assert a.z.tobytes() == b.z.tobytes() and a.history == b.history and a.iterations == b.iterations
