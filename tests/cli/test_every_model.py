"""Every command over every registered template (built in and entry points) and a template file.

``map``, ``solve`` and ``sweep`` apply to every model, legs with mass included (their map inputs are
the flight servo's setpoints); ``control`` to every model with massless legs; ``family`` needs the symmetric scheme (two legs on a
pitching body) and ``simulate`` the controlled robot (a hip torque per leg on a pitching body): for a
model without them the command refuses in one line that says why (exit status 2).
The point of each model is its template's example (``TEMPLATE["example"]``), or, where that is not
near a fixed point of the fixed-touchdown scheme, a known one (with the parameters it needs).
"""
import shutil
from pathlib import Path

import numpy as np
import pytest

from stridemap.cli import main
from stridemap.core.model import available_models, get_model
from stridemap.core.returnmap import ReturnMap
from stridemap.robot.presets import PRESETS

ROOT = Path(__file__).resolve().parents[2]
#: a template file, derived on the fly (a copy of the example monopod's)
TEMPLATE = ROOT / "examples" / "templates" / "monopod.py"
#: fixed-point guesses (state, touchdown angles [deg]) where the template's example is not one
GUESSES = {"slip": ([1.0, 7.0], [26.0]),
           # docs/massive.md's hopping cycle: a stance torque feeds the impact losses
           "massive_hopper": ([1.29, -0.05, 0.38, 3.2, 0.14, -0.6], [18.0])}
#: the parameters (--param NAME=VALUE) at the guesses of GUESSES
PARAMS = {"massive_hopper": ["--param", "tau_st=-12"]}
#: models with no fixed point near their example (docs/replica.md: the replica's bounding strides
#: with constant stance torques): solve fails there, naming the stalled residual
NO_FIXED_POINT = {"scout2_replica"}
MODELS = [*available_models(), "template-file"]


@pytest.fixture(scope="module")
def template_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("template")
    shutil.copy(TEMPLATE, d / "my_monopod.py")
    return d


@pytest.fixture(params=MODELS)
def model(request, template_dir):
    """(MODEL as given on the command line, the Model)."""
    name = str(template_dir / "my_monopod.py") if request.param == "template-file" else request.param
    return name, get_model(name)


def _point(name, m):
    """(state, touchdown angles [deg]) of the model's test point."""
    if m.name in GUESSES and name == m.name:
        return GUESSES[m.name]
    x, u = m.example
    return [float(v) for v in x], [float(np.degrees(v)) for v in u]


def _args(name, m):
    x, td = _point(name, m)
    return ",".join(repr(v) for v in x), [f"{v:.12g}" for v in td]


def _params(name, m):
    """The --param options of the model's test point (with its GUESSES entry)."""
    return PARAMS.get(m.name, []) if m.name in GUESSES and name == m.name else []


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _refused_in_one_line(rc, err, *reason):
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for r in reason:
        assert r in lines[0], lines[0]


def test_map(model, capsys):
    name, m = model
    state, td = _args(name, m)
    rc, out, err = _run(capsys, ["map", name, "--state", state, "--touchdown-deg", *td])
    assert rc == 0, err
    assert out.startswith(f"{m.name} stride: ")


def test_solve(model, capsys):
    name, m = model
    state, td = _args(name, m)
    rc, out, err = _run(capsys, ["solve", name, "--guess", state, "--touchdown-deg", *td, *_params(name, m)])
    if m.name in NO_FIXED_POINT:
        assert rc == 1 and "NoConvergenceError" in err and "stalled" in err, err
        return
    assert rc == 0, err
    assert out.startswith(f"{m.name} fixed_touchdown fixed point: converged")


def test_family(model, capsys):
    name, m = model
    x, _ = _point(name, m)
    y, xdot = x[m.state_names.index("y")], x[m.state_names.index("xdot")]
    rc, out, err = _run(capsys, ["family", name, "--apex-height", repr(y), "--speed", repr(xdot),
                                 "--max-points", "3"])
    if m.has_symmetric_scheme:
        assert rc == 0, err
        assert out.startswith(f"{m.name} family at y = ")
    else:
        _refused_in_one_line(rc, err, "family needs the symmetric scheme", m.name)


@pytest.mark.slow
def test_control(model, capsys):
    name, m = model
    state, td = _args(name, m)
    rc, out, err = _run(capsys, ["control", name, "--guess", state, "--touchdown-deg", *td, "--strides", "3",
                                 *_params(name, m)])
    if m.massive:
        _refused_in_one_line(rc, err, "control needs massless legs", m.name)
        return
    assert rc == 0, err
    assert out.startswith(f"{m.name} lqr controller at the fixed point")


def _torques(m) -> bool:
    """A hip torque declared by every leg, or legs with mass (the controller replaces their stance
    law): what the bounding controller needs."""
    return m.massive or len(m.torque_names) == m.nlegs


def _robot(m) -> bool:
    """What ``simulate`` runs with no options: a template a robot preset is for."""
    return m.name in PRESETS


@pytest.mark.slow
def test_simulate(model, capsys):
    """With no options the preset's robot runs; a template whose legs declare hip torques is told what
    to give (the preset's defaults are not its) and runs once given the controller and the start apex;
    one without hip torques is refused by name."""
    name, m = model
    rc, out, err = _run(capsys, ["simulate", name, "--strides", "2"])
    if _robot(m):
        assert rc == 0, err
        assert out.startswith(f"{m.name} controlled: ")
        return
    if not _torques(m):
        _refused_in_one_line(rc, err, f"model {m.name!r}: leg ", "declares no hip torque")
        return
    _refused_in_one_line(rc, err, "is required: the robot presets' defaults are for", "--touchdown-deg")
    state, td = _args(name, m)
    n = m.nlegs
    rc, out, err = _run(capsys, ["simulate", name, "--strides", "1", "--state", state, "--touchdown-deg", *td,
                                 "--torque", *["2"] * n, "--sweep-limit-deg", *["0"] * n])
    assert rc == 0, err
    assert out.startswith(f"{m.name} controlled: ")


def test_sweep(model, capsys, tmp_path, template_dir):
    """A two-cell map sweep (in this process): every cell the map's own stride, bit for bit."""
    name, m = model
    x, td = _point(name, m)
    spec_dir = template_dir if name.endswith(".py") else tmp_path
    spelled = Path(name).name if name.endswith(".py") else name      # relative to the spec's directory
    lines = [f'model = "{spelled}"', 'task = "map"', "[fixed]"]
    lines += [f"{s} = {v!r}" for s, v in zip(m.state_names, x) if s != "xdot"]
    lines += [f"{u}_deg = {v!r}" for u, v in zip(m.input_names, td)]
    speeds = [x[m.state_names.index("xdot")], 1.01 * x[m.state_names.index("xdot")]]
    lines += ["[axes]", f"xdot = [{speeds[0]!r}, {speeds[1]!r}]"]
    spec = spec_dir / f"sweep-{tmp_path.name}.toml"
    spec.write_text("\n".join(lines) + "\n")
    store = tmp_path / "s.zarr"
    rc, out, err = _run(capsys, ["sweep", str(spec), "--store", str(store), "--quiet"])
    assert rc == 0, err
    assert "2 cells, 0 failed" in out
    from stridemap.sweeps.engine import open_store
    ds = open_store(store)
    assert ds.attrs["model"] == m.name and ds.attrs["model_sha256"] == m.digest
    P = ReturnMap(m)
    for i, v in enumerate(speeds):
        state = [v if s == "xdot" else x[k] for k, s in enumerate(m.state_names)]
        s = P.evaluate(state, np.radians(td), jacobian=True)
        assert ds.next_apex.values[i].tobytes() == np.asarray(s.next, float).tobytes()
        if m.massive:   # the stride's energy flows
            assert ds.impact_loss.values[i] == s.impact_loss and ds.hip_work.values[i] == s.hip_work
