"""The robot sweep tasks: limit cycles of the controlled robot per cell (``robot_cycle``), continued
across the grid, with a status per cell, resumable; and the robot's basins (``robot_basin``)."""
import numpy as np
import pytest

from stridemap.robot.presets import DEFAULT as PRESET
from stridemap.sweeps.engine import compute_chunk, open_store, run_sweep
from stridemap.sweeps.spec import SpecError, load_spec, parse_spec
from stridemap.sweeps.tasks.robot import robot_setting
from stridemap.sweeps.tasks.robotmap import RobotMapSpec, robot_map

DEG = np.pi / 180
HEAD = 'model = "scout2"\ntask = "robot_cycle"\n'


def _spec(body, options=""):
    return parse_spec(HEAD + body + ("\n[options]\n" + options if options else ""))


def test_spec_names_degrees_and_conflicts():
    s = _spec("[fixed]\nback_sweep_limit_deg = -5\n[axes]\nb = [90.0, 80.0]\nV_nom = [24.4, 22.0]\n"
              "torque_offset = [0.0, 1.0]\n")
    assert s.shape == (2, 2, 2) and [a.kind for a in s.axes] == ["param", "input", "input"]
    assert dict(s.fixed)["back_sweep_limit"] == pytest.approx(-5 * DEG)
    with pytest.raises(SpecError, match="torque sets every leg's torque"):
        _spec("[fixed]\ntorque = 20.0\n[axes]\nback_torque = [10.0, 20.0]\n")
    with pytest.raises(SpecError, match="torque_offset both set"):
        _spec("[fixed]\ntorque = 20.0\n[axes]\ntorque_offset = [1.0, 2.0]\n")
    with pytest.raises(SpecError, match="only angles take the _deg suffix"):
        _spec("[axes]\ntorque_deg = [1.0, 2.0]\n")
    with pytest.raises(SpecError, match="unknown name 'V_nominal'"):
        _spec("[axes]\nV_nominal = [1.0, 2.0]\n")
    assert load_spec("examples/specs/robot_damping_torque.toml").shape == (4, 4)


def test_the_setting_of_a_cell_is_the_preset_with_the_cell_s_changes():
    s = _spec("[fixed]\nfront_torque = 20.0\ntorque_offset = 1.0\ntouchdown_angle_deg = 24.0\n[axes]\ni_max = [10.0]\n")
    st = robot_setting(s, s.cell_params((0,)), s.cell_inputs((0,)))
    assert st.map_spec.params.b == PRESET.damping and st.map_spec.drive.i_max == 10.0
    np.testing.assert_allclose(st.u, [24 * DEG, 24 * DEG, PRESET.torque[0] + 1.0, 20.0, -5 * DEG, -5 * DEG])
    assert robot_map(st.map_spec) is robot_map(RobotMapSpec.of(b=PRESET.damping, drive={"i_max": 10.0}, compiled=True))


@pytest.mark.slow
def test_a_sweep_resumes_after_an_interruption_and_records_statuses(tmp_path, monkeypatch):
    """Two chunks from the preset's start apex (b = 90: the preset's cycle; b = 150: Newton fails); the
    run is interrupted after the first; the same call finishes only the second; a third changes nothing."""
    import stridemap.sweeps.engine as engine
    spec = _spec("[axes]\nb = [90.0, 150.0]\n", 'chunk_cells = 1\nguess = "fixed"\nmaxiter = 8\n')
    out = tmp_path / "r.zarr"
    real, calls = engine.compute_chunk, []

    def dies_on_second(spec, c):
        calls.append(c)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(spec, c)
    monkeypatch.setattr(engine, "compute_chunk", dies_on_second)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, local=True, progress=False)
    monkeypatch.undo()
    summary = run_sweep(spec, out, local=True, progress=False)
    assert summary.computed_chunks == 1 and summary.resumed_chunks == 1
    assert summary.outcomes == {"converged": 1, "newton_failed": 1}
    ds = open_store(out).load()
    assert ds.status.values.tolist() == ["converged", "newton_failed"]
    assert ds.guess_from.values.tolist() == ["fixed", ""]
    assert ds.error_code.values.tolist() == [0, 0]
    assert ds.speed.values[0] == pytest.approx(1.3566, abs=1e-4) and ds.verdict.values[0] == "stable"
    assert ds.spectral_radius.values[0] == pytest.approx(0.9702, abs=1e-4)
    assert np.isnan(ds.speed.values[1]) and ds.residual.values[1] > 1e-3
    s = ds.isel(b=0)
    p = robot_map(RobotMapSpec.of(b=90.0)).params
    assert float(s.sr_el) == pytest.approx(float(s.battery_energy / s.stride_time / (p.m * p.g * s.speed)))
    assert float(s.hip_work) == pytest.approx(float(s.damper_loss), rel=1e-6)      # a cycle: E_end = E_start
    assert (s.limited_share.values > 0.5).all() and (s.limited_share.values <= 1).all()
    again = run_sweep(spec, out, local=True, progress=False)
    assert again.already_complete and again.computed_chunks == 0


def test_no_limit_cycle_is_not_a_failed_newton():
    """Touchdown at 12 deg: the stride from the guess fails before Newton starts (no limit cycle found);
    a torque beyond the drive's reach is the cell's error."""
    a = compute_chunk(_spec("[axes]\ntouchdown_angle_deg = [12.0]\n", 'guess = "fixed"\n'), 0)["arrays"]
    assert a["status"].tolist() == ["no_limit_cycle"] and a["error_code"].tolist() == [0]
    a = compute_chunk(_spec("[axes]\ntorque = [100.0]\n"), 0)["arrays"]
    assert a["error_code"].tolist() != [0] and "torque" in a["error"][0] and a["status"].tolist() == [""]


@pytest.mark.slow
def test_continuation_solves_a_cell_that_fails_from_the_fixed_guess():
    """b = 50, 45, 40 N s/m with at most 5 Newton iterations: the b = 40 cycle is found from its solved
    neighbours (secant along b), not from the preset's start apex; the cycles found both ways agree."""
    body, opts = "[axes]\nb = [50.0, 45.0, 40.0]\n", "maxiter = 5\n"
    cont = compute_chunk(_spec(body, opts), 0)["arrays"]
    fixed = compute_chunk(_spec(body, opts + 'guess = "fixed"\n'), 0)["arrays"]
    assert cont["status"].tolist() == ["converged"] * 3
    assert cont["guess_from"].tolist() == ["seed", "neighbour:b", "neighbour:b"]
    assert fixed["status"].tolist() == ["converged", "converged", "newton_failed"]
    np.testing.assert_allclose(cont["apex"][:2], fixed["apex"][:2], atol=1e-8)
    assert cont["speed"][2] == pytest.approx(1.604, abs=1e-3)     # docs/robot.md, fixed controller at b = 40


def test_robot_basin_through_the_engine():
    """The default cycle's basin on a 2-cell slice: the fixed controller and an LQR law on both inputs."""
    text = ('model = "scout2"\ntask = "robot_basin"\n[axes]\ny = [0.35]\nthetadot_deg = [-11.5, 10.0]\n'
            '[options]\nmax_strides = 8\nconverge_tol = 1e-3\ncontroller = "{}"\n')
    fixed = compute_chunk(parse_spec(text.format("fixed")), 0)["arrays"]
    lqr = compute_chunk(parse_spec(text.format("lqr")), 0)["arrays"]
    assert fixed["outcome"][0, 0] == "converged" and fixed["outcome"][0, 1] == "ExtraTouchdownError"
    assert lqr["outcome"].tolist() == [["converged", "converged"]]
    assert lqr["start"][0, 1, 3] == pytest.approx(10 * DEG)
    with pytest.raises(SpecError, match="takes no \\[fixed\\]"):
        parse_spec('model = "scout2"\ntask = "robot_basin"\n[fixed]\ntheta = 0.0\n[axes]\ny = [0.35]\nxdot = [1.4]\n')
    with pytest.raises(SpecError, match="r must have 2 values"):
        parse_spec(text.format("lqr").replace("[axes]", "[target]\ntorque_offset = 1.0\n[axes]")
                   + 'lqr_inputs = "torque"\nr = [1.0, 1.0, 1.0]\n')


@pytest.mark.slow
def test_legs_with_mass_through_the_robot_sweep():
    """The Scout II replica (legs with mass) in the robot_cycle task: its preset's cycle (0.4 of the leg
    mass, the default controller) at the first cell and continued in the torque to the second, on the
    compiled map; the specific resistances divide by the whole robot's mass."""
    from stridemap.robot.limitcycle import robot_mass
    from stridemap.robot.presets import SCOUT2_REPLICA
    spec = parse_spec('model = "scout2_replica"\ntask = "robot_cycle"\n[axes]\ntorque_offset = [0.0, 0.5]\n')
    a = compute_chunk(spec, 0)["arrays"]
    assert a["status"].tolist() == ["converged", "converged"], a["error"]
    assert a["guess_from"].tolist() == ["seed", "neighbour:torque_offset"]
    assert a["apex"].shape == (2, 8) and a["eig_real"].shape == (2, 8)
    np.testing.assert_allclose(a["apex"][0], SCOUT2_REPLICA.start, atol=1e-8)
    assert (a["spectral_radius"] < 1).all() and a["torque"][1].tolist() == [27.5, 29.8]
    st = robot_setting(spec, spec.cell_params((0,)), spec.cell_inputs((0,)))
    R = robot_map(st.map_spec)
    assert R.params.mu == dict(SCOUT2_REPLICA.params)["mu"] and R.damping == 90.0
    s = R.evaluate(a["apex"][0], st.u, jacobian=False)
    assert a["sr_el"][0] == pytest.approx(s.battery_energy / (robot_mass(R) * R.params.g * s.x_advance), rel=1e-9)
    assert robot_mass(R) == pytest.approx(19.32 + 4 * 0.388)
