"""stridemap control (cli/app.py): the designed controller in JSON and text, bad input, step limits."""
import json

import numpy as np
import pytest

from stridemap.cli.app import main

from conftest import Q_FIG310, R_FIG310


def test_cli_control_lqr_json(capsys):
    rc = main(["control", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["energy_level"] and out["coordinates"] == ["theta", "xdot", "thetadot"]
    assert out["fixed_point"]["spectral_radius_passive"] > 1.5 > 1 > out["closed_loop_spectral_radius"]
    assert out["run"]["failure"] is None and out["run"]["converged_at"] is not None


@pytest.mark.parametrize("argv, match", [
    (["--r=-1,1"], "positive definite"),
    (["--design", "place"], "needs --poles"),
    (["--design", "place", "--poles", "0.1,0.2"], "3 values"),
    (["--design", "deadbeat", "--q", "1,1,1"], "belong to lqr"),
    (["--limit-deg", "95"], "--limit-deg"),
    (["--step-limits", "0"], "--step-limits"),
    (["--design", "passive", "--poles", "0.1,0.2,0.3"], "not to passive"),
])
def test_cli_control_bad_input(capsys, argv, match):
    rc = main(["control", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944", *argv])
    assert rc == 2 and match in capsys.readouterr().err


def test_cli_control_step_limits(capsys, scout2, fig310, ctrl):
    """--step-limits K: the terrain module's bisection for the designed controller, in JSON and text."""
    from stridemap.control.terrain import step_limit
    argv = ["control", "scout2", "--touchdown-deg", "16", "12", "--guess", "0.38,0,1.4,2.0944",
            "--q", ",".join(repr(float(v)) for v in np.diag(Q_FIG310)), "--r", ",".join(repr(float(v)) for v in np.diag(R_FIG310)),
            "--step-limits", "8"]
    assert main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)["step_limits"]
    for d in ("down", "up"):
        ref = step_limit(scout2, ctrl, fig310.state, 8, d)
        assert out[d]["limit"] == ref.limit and out[d]["failed"] == ref.failed and out[d]["failure"] == ref.failure
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert f"largest step down survived for 8 strides: {1000 * out['down']['limit']:.2f} mm" in text


def test_cli_control_perturbs_a_state_that_is_zero_at_the_fixed_point(capsys):
    """biped_walk's last state ẏ is 0 at x*: --perturb 0.01 once moved it by 0 and reported
    'converged after 0 strides'; now by 0.01 × 0.1 m/s, and the LQR loop converges."""
    rc = main(["control", "biped_walk", "--touchdown-deg", "21", "--guess", "0.978,1.09,0", "--perturb", "0.01",
               "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and abs(out["fixed_point"]["state"]["ydot"]) < 1e-9
    np.testing.assert_allclose(out["run"]["start"]["ydot"], 1e-3, rtol=1e-6)
    assert out["run"]["failure"] is None and out["run"]["converged_at"] > 0
