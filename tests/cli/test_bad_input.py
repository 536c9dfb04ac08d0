"""The bad-input corpus: every public entry point, every way to call it wrongly, the error it gives.

One table, so a reader sees the whole corpus: (call, exception class, message fragment).
The fragment is a regular expression searched in the message; it names the argument at
fault (and usually the allowed range), so the user knows what to change. Nothing here
may be accepted by silent conversion: a (2, 2) array is not a state,
``True`` is not 1.0, ``"0.35"`` is not 0.35, a complex number is not real.

Errors from the *dynamics* of a valid input (no touchdown, re-touch, pitch-over, ...)
are stride outcomes and are tested with the return map (``tests/core/test_returnmap.py``);
the command line's usage errors are in ``tests/cli/test_app.py``.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import DEG
from stridemap import IntegrationError, ReturnMap, ToeStubError, get_model
from stridemap.core.params import Scout2Params, SlipParams
from stridemap.solvers.continuation import symmetric_family
from stridemap.solvers.fixedpoint import fixed_touchdown, neutral_angle, pronking_guess, symmetric
from stridemap.solvers.newton import gauss_newton
from stridemap.solvers.stability import energy_gradient
from stridemap.robot.controller import BoundingController
from stridemap.robot.drive import DriveParams
from stridemap.robot.config import from_toml_text

X2 = [0.32, 0.0, 1.42, 143.75 * DEG]      # a valid Scout II apex state (Fig. 3.10)
U2 = [16 * DEG, 12 * DEG]                 # and touchdown angles
XS, US = [1.0, 7.0], [26 * DEG]           # a valid SLIP stride
GUESS = (0.38, 0.0, 1.4, 120 * DEG)       # the thesis's Fig. 3.10 guess
NEWTON = lambda z: (np.array([z[0] ** 2 - 2.0]), np.array([[2 * z[0]]]), None)  # noqa: E731

# (id, call(m) with m.scout2 / m.slip the default maps, exception class, message regex)
CORPUS = [
    # -- model and ReturnMap options ------------------------------------------------------------
    ("unknown model", lambda m: get_model("hexapod"), ValueError, "valid models: slip, scout2"),
    ("model name in a list", lambda m: ReturnMap(["slip"]), ValueError, r"unknown model \['slip'\]; valid models"),
    ("params of another model", lambda m: ReturnMap("scout2", SlipParams()), ValueError,
     "params for 'scout2' must be a Scout2Params"),
    ("tol too loose", lambda m: ReturnMap("slip", tol=1.0), ValueError, r"tol must be a number in \[1e-15, 1e-3\]"),
    ("tol bool", lambda m: ReturnMap("slip", tol=True), ValueError, "tol must be a number"),
    ("tol string", lambda m: ReturnMap("slip", tol="1e-12"), ValueError, "tol must be a number"),
    ("t_max negative", lambda m: ReturnMap("slip", t_max=-1.0), ValueError, "t_max must be a positive time"),
    ("t_max bool", lambda m: ReturnMap("slip", t_max=True), ValueError, "t_max must be a positive time"),
    ("t_max string", lambda m: ReturnMap("slip", t_max="2"), ValueError, "t_max must be a positive time"),
    ("compiled word", lambda m: ReturnMap("slip", compiled="yes"), ValueError, "compiled must be 'auto', True or False"),
    ("compiled int", lambda m: ReturnMap("slip", compiled=1), ValueError, "compiled must be 'auto', True or False"),
    # -- parameters --------------------------------------------------------------------------------
    ("m zero", lambda m: Scout2Params(m=0.0), ValueError, "'m' must be > 0"),
    ("I negative", lambda m: Scout2Params(I=-1.0), ValueError, "'I' must be > 0"),
    ("l0 zero", lambda m: Scout2Params(l0=0.0), ValueError, "'l0' must be > 0"),
    ("k_b negative", lambda m: Scout2Params(k_b=-5.0), ValueError, "'k_b' must be > 0"),
    ("g zero", lambda m: Scout2Params(g=0.0), ValueError, "'g' must be > 0"),
    ("b negative", lambda m: Scout2Params(b=-0.1), ValueError, "'b' must be >= 0"),
    ("L nan", lambda m: Scout2Params(L=math.nan), ValueError, "'L' must be finite"),
    ("k_f inf", lambda m: Scout2Params(k_f=math.inf), ValueError, "'k_f' must be finite"),
    ("k huge int", lambda m: SlipParams(k=10 ** 400), ValueError, "'k' must be finite"),
    ("slip k zero", lambda m: SlipParams(k=0), ValueError, "'k' must be > 0"),
    ("unknown parameter", lambda m: SlipParams().replace(kk=1.0), ValueError, "unknown parameter.*valid names"),
    ("m bool", lambda m: Scout2Params(m=True), ValueError, r"'m' must be a real number, got True \(bool\)"),
    ("numpy bool", lambda m: SlipParams(g=np.bool_(True)), ValueError, "'g' must be a real number"),
    ("k_b numeric string", lambda m: Scout2Params(k_b="7040"), ValueError, "'k_b' must be a real number, got '7040'"),
    ("replace with string", lambda m: Scout2Params().replace(L="0.3"), ValueError, "'L' must be a real number"),
    ("I complex", lambda m: Scout2Params(I=1 + 0j), ValueError, "'I' must be a real number"),
    ("b None", lambda m: SlipParams(b=None), ValueError, "'b' must be a real number"),
    ("extreme damping", lambda m: ReturnMap("scout2", Scout2Params(b=1e9)).evaluate([0.36, 0.01, 2.2, 1.9], U2),
     IntegrationError, "integrator failed"),
    # -- states and touchdown angles of ReturnMap.evaluate -----------------------------------------
    ("y nan", lambda m: m.slip.evaluate([math.nan, 7.0], US), ValueError, "apex state y must be finite"),
    ("xdot inf", lambda m: m.slip.evaluate([1.0, math.inf], US), ValueError, "apex state xdot must be finite"),
    ("state too short", lambda m: m.slip.evaluate([1.0], US), ValueError,
     r"slip apex state x needs 2 numbers \(y, xdot\), got 1"),
    ("state too long", lambda m: m.scout2.evaluate(X2 + [0.0], U2), ValueError, "apex state x needs 4 numbers"),
    ("y negative", lambda m: m.slip.evaluate([-1.0, 7.0], US), ValueError, "apex height y must be > 0 m"),
    ("theta past vertical", lambda m: m.scout2.evaluate([0.36, 1.6, 2.2, 1.0], U2), ValueError,
     r"pitch angle theta must be within \(-pi/2, pi/2\)"),
    ("leg pointing up", lambda m: m.scout2.evaluate([0.35, 0.0, 1.0, 1.0], [100 * DEG, 10 * DEG]), ValueError,
     "back_touchdown_angle must be a finite angle in .-90°, 90°."),
    ("angle nan", lambda m: m.slip.evaluate(XS, [math.nan]), ValueError, "touchdown_angle must be a finite angle"),
    ("hip below ground", lambda m: m.scout2.evaluate([0.1, 0.5, 1.0, 1.0], [0.3, 0.3]), ValueError,
     "the back hip is at or below the ground"),
    ("toe below ground (toe stub)", lambda m: m.scout2.evaluate([0.30, 0.0, 1.0, 1.0], [5 * DEG, 30 * DEG]),
     ToeStubError, "toe stub.*back hip.*increase .back_touchdown_angle"),
    ("state 2-D", lambda m: m.scout2.evaluate(np.array(X2).reshape(2, 2), U2), ValueError,
     r"scout2 apex state x must be a 1-D sequence of 4 numbers .*shape \(2, 2\)"),
    ("state column", lambda m: m.scout2.evaluate(np.array(X2).reshape(4, 1), U2), ValueError,
     r"apex state x must be a 1-D sequence .*shape \(4, 1\)"),
    ("state nested list", lambda m: m.slip.evaluate([XS], US), ValueError, r"apex state x must be a 1-D .*\(1, 2\)"),
    ("state with bool", lambda m: m.scout2.evaluate([0.32, False, 1.42, 2.5], U2), ValueError,
     r"apex state x .*False \(bool\) is not a real number"),
    ("state bool array", lambda m: m.slip.evaluate(np.array([True, True]), US), ValueError,
     r"apex state x .*True \(bool\) is not a real number"),
    ("state numeric strings", lambda m: m.slip.evaluate(["1.0", "7.0"], US), ValueError,
     r"apex state x .*'1.0' \(str\) is not a real number"),
    ("state string", lambda m: m.slip.evaluate("1.0,7.0", US), ValueError, "apex state x .*got the string '1.0,7.0'"),
    ("state complex", lambda m: m.slip.evaluate(np.array([1.0, 7.0 + 0j]), US), ValueError,
     "apex state x .*is not a real number"),
    ("state with None", lambda m: m.scout2.evaluate([0.32, None, 1.42, 2.5], U2), ValueError,
     r"apex state x .*None \(NoneType\) is not a real number"),
    ("state scalar", lambda m: m.slip.evaluate(1.0, US), ValueError, "apex state x must be a 1-D .*got the scalar 1.0"),
    ("state huge int", lambda m: m.slip.evaluate([1.0, 10 ** 400], US), ValueError,
     r"slip apex state x must hold finite numbers"),
    ("state object array with string", lambda m: m.slip.evaluate(np.array([1.0, "7"], dtype=object), US), ValueError,
     r"apex state x .*'7' \(str\) is not a real number"),
    ("state dict", lambda m: m.slip.evaluate({"y": 1.0, "xdot": 7.0}, US), ValueError,
     r"apex state x .*\(dict\) is not a real number"),
    ("angles 2-D", lambda m: m.scout2.evaluate(X2, np.array(U2).reshape(2, 1)), ValueError,
     r"scout2 touchdown angles u must be a 1-D sequence of 2 numbers .*shape \(2, 1\)"),
    ("angles bool", lambda m: m.scout2.evaluate(X2, [True, 0.2]), ValueError,
     r"touchdown angles u .*True \(bool\) is not a real number"),
    ("angles strings", lambda m: m.scout2.evaluate(X2, ["0.28", "0.21"]), ValueError,
     "touchdown angles u .*'0.28' .str. is not a real number"),
    ("angles scalar for two legs", lambda m: m.scout2.evaluate(X2, 0.3), ValueError,
     "touchdown angles u must be a 1-D sequence of 2 numbers .*got the scalar 0.3"),
    ("angles too few", lambda m: m.scout2.evaluate(X2, [0.3]), ValueError,
     r"touchdown angles u needs 2 numbers \(back_touchdown_angle, front_touchdown_angle\), got 1"),
    ("call 2-D state", lambda m: m.slip(np.array([[1.0], [7.0]]), US), ValueError, "apex state x must be a 1-D"),
    # -- the other ReturnMap methods ----------------------------------------------------------------
    ("energy too short", lambda m: m.scout2.energy([0.3, 1.0]), ValueError, "scout2 apex state x needs 4 numbers"),
    ("energy nan", lambda m: m.scout2.energy([math.nan, 0, 1, 1]), ValueError, "apex state y must be finite"),
    ("energy 2-D", lambda m: m.scout2.energy(np.ones((2, 2))), ValueError, r"apex state x must be a 1-D.*\(2, 2\)"),
    ("energy strings", lambda m: m.slip.energy(["1", "7"]), ValueError, "apex state x .*'1' .str. is not a real"),
    ("iterate n float", lambda m: m.slip.iterate(XS, US, 2.5), ValueError, "n .the number of strides. must be an integer"),
    ("iterate n string", lambda m: m.slip.iterate(XS, US, "3"), ValueError, "n .the number of strides. must be an integer"),
    ("iterate n negative", lambda m: m.slip.iterate(XS, US, -1), ValueError, "n .the number of strides. must be >= 0"),
    ("iterate 2-D state", lambda m: m.slip.iterate(np.ones((1, 2)), US, 1), ValueError, "apex state x must be a 1-D"),
    ("trajectory n zero", lambda m: m.slip.trajectory(XS, US, n=0), ValueError, "2 <= n <= 100000"),
    ("trajectory n one", lambda m: m.slip.trajectory(XS, US, n=1), ValueError, "2 <= n <= 100000"),
    ("trajectory n float", lambda m: m.slip.trajectory(XS, US, n=2.5), ValueError, "2 <= n <= 100000"),
    ("trajectory 2-D state", lambda m: m.slip.trajectory(np.ones((2, 1)), US), ValueError, "apex state x must be a 1-D"),
    ("stats 2-D angles", lambda m: m.slip.integrator_stats(XS, [[26 * DEG]]), ValueError, "touchdown angles u must be a 1-D"),
    ("energy gradient 2-D", lambda m: energy_gradient("scout2", Scout2Params(), np.ones((2, 2))), ValueError,
     r"apex state x must be a 1-D.*\(2, 2\)"),
    ("energy gradient short", lambda m: energy_gradient("scout2", Scout2Params(), [0.3, 1.0]), ValueError,
     "apex state x needs 4 numbers"),
    ("energy gradient bool", lambda m: energy_gradient("slip", SlipParams(), [1.0, True]), ValueError,
     r"True \(bool\) is not a real number"),
    # -- fixed points -------------------------------------------------------------------------------
    ("unknown pin", lambda m: fixed_touchdown(m.scout2, U2, GUESS, pin=("z", 1.0)), ValueError,
     "unknown pin 'z' for scout2; valid: energy, y, xdot, thetadot"),
    ("pin not a pair", lambda m: fixed_touchdown(m.scout2, U2, GUESS, pin="energy"), ValueError,
     r"pin must be a \(name, value\) pair"),
    ("pin value string", lambda m: fixed_touchdown(m.scout2, U2, GUESS, pin=("energy", "150")), ValueError,
     "pin 'energy' value must be a real number"),
    ("pin value nan", lambda m: fixed_touchdown(m.scout2, U2, GUESS, pin=("y", math.nan)), ValueError,
     "pin 'y' value must be finite"),
    ("fixed-point tol", lambda m: fixed_touchdown(m.scout2, U2, GUESS, tol=1.0), ValueError,
     r"tol must be a residual bound in \(0, 1\)"),
    ("maxiter bool", lambda m: fixed_touchdown(m.scout2, U2, GUESS, maxiter=True), ValueError,
     "maxiter must be a positive integer"),
    ("guess 2-D", lambda m: fixed_touchdown(m.scout2, U2, np.array(GUESS).reshape(2, 2)), ValueError,
     r"guess must be a 1-D sequence of 4 numbers \(y, theta, xdot, thetadot\).*\(2, 2\)"),
    ("guess too short", lambda m: fixed_touchdown(m.scout2, U2, GUESS[:3]), ValueError, "guess needs 4 numbers"),
    ("guess nan", lambda m: fixed_touchdown(m.scout2, U2, (0.38, math.nan, 1.4, 2.0)), ValueError,
     "guess theta must be finite"),
    ("guess strings", lambda m: fixed_touchdown(m.slip, US, ["1", "7"]), ValueError, "guess .*'1' .str. is not a real"),
    ("touchdown 2-D", lambda m: fixed_touchdown(m.scout2, [U2], GUESS), ValueError,
     r"touchdown must be a 1-D sequence of 2 numbers.*\(1, 2\)"),
    ("touchdown strings", lambda m: fixed_touchdown(m.scout2, ["16", "12"], GUESS), ValueError,
     "touchdown .*'16' .str. is not a real number"),
    ("symmetric y negative", lambda m: symmetric(m.scout2, -0.35, 1.0, 1.0), ValueError, "apex height y must be > 0"),
    ("symmetric xdot nan", lambda m: symmetric(m.scout2, 0.35, math.nan, 1.0), ValueError, "xdot must be finite"),
    ("symmetric pitch rate huge", lambda m: symmetric(m.scout2, 0.35, 3.0, 1e12), ValueError,
     "pitch rate must be within"),
    ("symmetric y bool", lambda m: symmetric(m.scout2, True, 1.0, 1.0), ValueError, r"y must be a real number, got True"),
    ("symmetric speed string", lambda m: symmetric(m.scout2, 0.35, "1.0", 1.0), ValueError,
     "xdot must be a real number, got '1.0'"),
    ("symmetric guess 2-D", lambda m: symmetric(m.scout2, 0.35, 3.0, 1.0, guess=np.zeros((3, 1))), ValueError,
     r"guess must be a 1-D sequence of 3 numbers \(theta, back_touchdown_angle, front_touchdown_angle\)"),
    ("symmetric for slip", lambda m: symmetric(m.slip, 1.0, 7.0, 0.0), ValueError, "symmetric scheme .* needs two legs on a pitching body; slip has 1 leg.*use neutral_angle"),
    ("neutral y negative", lambda m: neutral_angle(m.slip, -1.0, 7.0), ValueError, "apex height y must be > 0"),
    ("neutral speed bool", lambda m: neutral_angle(m.slip, 1.0, True), ValueError, "xdot must be a real number"),
    ("neutral guess 2-D", lambda m: neutral_angle(m.slip, 1.0, 7.0, guess=[[0.5]]), ValueError,
     "guess must be a 1-D sequence of 1 number"),
    ("neutral for scout2", lambda m: neutral_angle(m.scout2, 0.35, 1.0), ValueError, "neutral_angle needs one leg and no pitch; scout2 has 2 leg.*use symmetric"),
    ("pronking guess string", lambda m: pronking_guess(m.scout2, "0.35", 1.0), ValueError, "y must be a real number"),
    ("newton tol bool", lambda m: gauss_newton(NEWTON, [1.0], tol=True), ValueError, "tol must be a residual bound"),
    ("newton guess nan", lambda m: gauss_newton(NEWTON, [math.nan]), ValueError, "initial guess must be finite"),
    # -- continuation ----------------------------------------------------------------------------
    ("family for slip", lambda m: symmetric_family(m.slip, 1.0, 7.0), ValueError, "symmetric families need two legs on a pitching body"),
    ("family thetadot_max negative", lambda m: symmetric_family(m.scout2, 0.35, 1.0, thetadot_max=-1.0), ValueError,
     "thetadot_max must be a positive pitch rate"),
    ("family thetadot_max string", lambda m: symmetric_family(m.scout2, 0.35, 1.0, thetadot_max="1"), ValueError,
     "thetadot_max must be a real number"),
    ("family direction", lambda m: symmetric_family(m.scout2, 0.35, 1.0, direction=0), ValueError,
     "direction must be .1 or -1"),
    ("family step order", lambda m: symmetric_family(m.scout2, 0.35, 1.0, step=1e-5), ValueError,
     "need 0 < step_min <= step <= step_max"),
    ("family max_points zero", lambda m: symmetric_family(m.scout2, 0.35, 1.0, max_points=0), ValueError,
     "max_points must be >= 1"),
    ("family max_points float", lambda m: symmetric_family(m.scout2, 0.35, 1.0, max_points=2.5), ValueError,
     "max_points must be an integer"),
    ("family start 2-D", lambda m: symmetric_family(m.scout2, 0.35, 1.0, start=np.zeros((2, 2))), ValueError,
     r"start must be a 1-D sequence of 4 numbers \(theta, back_touchdown_angle, front_touchdown_angle, thetadot\)"),
    ("family speed nan", lambda m: symmetric_family(m.scout2, 0.35, math.nan), ValueError, "xdot must be finite"),
    # -- the controlled robot: drive, controller, TOML config (stridemap.robot.config) ------------------
    ("drive negative resistance", lambda m: DriveParams(R_in=-0.1), ValueError, "drive parameter 'R_in' must be >= 0"),
    ("controller sweep limit ahead", lambda m: BoundingController(touchdown=[0.3, 0.3], torque=[10, 10],
                                                                  sweep_limit=[0.4, -0.1]), ValueError,
     r"'sweep_limit\[0\]' = 0.4 rad is ahead of the touchdown angle"),
    ("controller torque unreachable", lambda m: BoundingController(touchdown=[0.3, 0.3], torque=[10, 80.0],
                                                                   sweep_limit=[0, 0]), ValueError,
     r"'torque\[1\]' = 80.0 N m of leg 'front' is beyond what the amplifiers can reach"),
    ("config negative resistance", lambda m: from_toml_text("[drive]\nR_in = -0.2"), ValueError,
     r"config \[drive\] R_in: drive parameter 'R_in' must be >= 0"),
    ("config sweep limit ahead", lambda m: from_toml_text("[controller]\nsweep_limit_deg = [30.0, -5.0]"),
     ValueError, r"config \[controller\] sweep_limit_deg: controller 'sweep_limit\[0\]'.* is ahead of the touchdown"),
    ("config torque unreachable", lambda m: from_toml_text("[controller]\ntorque = [70.0, 20.0]"), ValueError,
     r"config \[controller\] torque: controller 'torque\[0\]' = 70.0 N m .*beyond what the amplifiers can reach"),
    ("config torque one value", lambda m: from_toml_text("[controller]\ntorque = [20.0]"), ValueError,
     r"config \[controller\] torque must be a list of 2 numbers \(one per leg\)"),
    ("config torque string", lambda m: from_toml_text("[controller]\ntorque = ['20', 20.0]"), ValueError,
     r"config \[controller\] torque must be a finite number, got '20'"),
    ("config unknown drive key", lambda m: from_toml_text("[drive]\nR_out = 1.0"), ValueError,
     r"config \[drive\] R_out: unknown drive parameter; valid: V_nom"),
    ("config unknown table", lambda m: from_toml_text("[motor]\nK = 1.0"), ValueError,
     r"config unknown table\(s\) \['motor'\]"),
    ("config drive bool", lambda m: from_toml_text("[drive]\nR_A = true"), ValueError,
     r"config \[drive\] R_A must be a number, got True"),
    ("config start height", lambda m: from_toml_text("[start]\nstate = [-0.3, 0, 1, 0]"), ValueError,
     r"config \[start\] state: apex height y must be > 0 m"),
    ("config bad toml", lambda m: from_toml_text("[drive\nR_A = 1"), ValueError, "config is not valid TOML"),
    ("config negative damping", lambda m: from_toml_text("[params]\nb = -1.0"), ValueError,
     r"config \[params\] b: damping 'b' must be >= 0 N s/m"),
]


@pytest.fixture(scope="module")
def maps(scout2, slip):
    return SimpleNamespace(scout2=scout2, slip=slip)


@pytest.mark.parametrize("call,error,fragment", [c[1:] for c in CORPUS], ids=[c[0] for c in CORPUS])
def test_bad_input_gives_a_specific_error(maps, call, error, fragment):
    with pytest.raises(error, match=fragment) as ei:
        call(maps)
    assert type(ei.value) is error  # the class itself, not a generic subclass or parent
    assert "\n" not in str(ei.value).split(" at t=")[0]  # one line (stride errors append their events)


def test_corpus_ids_are_unique():
    ids = [c[0] for c in CORPUS]
    assert len(ids) == len(set(ids))


# -- what is accepted: real numbers of any NumPy or Python type, no conversion of anything else ------
def test_numpy_and_integer_numbers_are_accepted(maps):
    p = Scout2Params(m=np.float32(19.32), k_b=np.int64(7040), L=np.array(0.276))
    assert p.m == pytest.approx(19.32) and p.k_b == 7040.0 and type(p.L) is float
    a = maps.slip.evaluate(np.array([1, 7]), np.float64(26 * DEG), jacobian=False)   # int state, scalar angle
    b = maps.slip.evaluate((1.0, 7.0), [26 * DEG], jacobian=False)
    assert np.array_equal(a.next, b.next) and a.state.dtype == float
    c = maps.scout2.evaluate(np.array(X2, dtype=object), tuple(U2), jacobian=False)   # objects, all real numbers
    assert c.label == "double_stance" and np.array_equal(c.state, X2)


def test_state_is_copied_not_aliased(maps):
    x = np.array(XS)
    s = maps.slip.evaluate(x, US, jacobian=False)
    x[0] = 2.0
    assert s.state[0] == 1.0
