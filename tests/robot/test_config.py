"""Robot configuration from TOML: defaults, overrides, validation naming the table and key."""
import math

import pytest

from stridemap.robot.drive import DriveParams
from stridemap.core.params import Scout2Params
from stridemap.robot.config import DEFAULT_CONTROLLER, DEFAULT_START, build, from_toml_text, load


def test_defaults():
    cfg = build({})
    assert cfg.params == {"b": 90.0} and cfg.drive == DriveParams() and cfg.start == DEFAULT_START
    assert cfg.controller.torque == DEFAULT_CONTROLLER["torque"]
    assert cfg.controller.touchdown[0] == pytest.approx(math.radians(DEFAULT_CONTROLLER["touchdown_deg"][0]))


def test_file_values_and_overrides(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text('[drive]\nV_nom = 22.0\n[controller]\ntouchdown_deg = [20, 18]\nsweep_reference = "ground"\n')
    cfg = load(f, overrides={"controller": {"torque": [5.0, 6.0]}, "drive": {"R_in": 0.2}})
    assert cfg.drive.V_nom == 22.0 and cfg.drive.R_in == 0.2
    assert cfg.controller.sweep_reference == "ground" and cfg.controller.torque == (5.0, 6.0)
    assert cfg.controller.drive is cfg.drive      # the controller is validated against the same drive


def test_params_validated_against_the_model_type():
    with pytest.raises(ValueError, match=r"config \[params\] k_b: .*'k_b' must be > 0"):
        from_toml_text("[params]\nk_b = -1.0", params_type=Scout2Params)
    with pytest.raises(ValueError, match=r"config \[start\] state must be a list of 4 numbers"):
        from_toml_text("[start]\nstate = [0.3, 0.0]")
    with pytest.raises(ValueError, match=r"config \[start\] extra: unknown key"):
        from_toml_text("[start]\nextra = 1")
    with pytest.raises(ValueError, match=r"config \[controller\] sweep_reference must be"):
        from_toml_text('[controller]\nsweep_reference = "hip"')


def test_the_defaults_are_the_robot_preset():
    """The configuration's defaults are a named preset of the robot subpackage, and so is the model of
    ControlledMap; the preset's damping is the Scout II template's declared virtual-leg damping."""
    import inspect

    from stridemap.core.model import get_model
    from stridemap.robot.controlled import ControlledMap
    from stridemap.robot.presets import DEFAULT, SCOUT2, RobotPreset
    assert DEFAULT is SCOUT2 and DEFAULT_START == SCOUT2.start and DEFAULT_CONTROLLER == SCOUT2.controller
    assert SCOUT2.damping == get_model(SCOUT2.model).constants["virtual_damping"].value
    assert len(SCOUT2.start) == len(get_model(SCOUT2.model).state_names)
    assert inspect.signature(ControlledMap.__init__).parameters["model"].default is None
    other = RobotPreset(model="scout2", touchdown_deg=(20.0, 18.0), torque=(10.0, 11.0), sweep_limit_deg=(0.0, 0.0),
                        sweep_reference="ground", start=(0.33, 0.0, 1.2, 0.5), damping=45.0)
    cfg = build({}, preset=other)
    assert cfg.params == {"b": 45.0} and cfg.start == other.start and cfg.controller.torque == (10.0, 11.0)
    assert cfg.controller.sweep_reference == "ground"


def test_without_a_preset_the_controller_and_start_must_be_given():
    """A model no robot preset is for takes none of its defaults (not its damping either)."""
    kw = dict(legs=("leg",), nstate=2, preset=None)
    with pytest.raises(ValueError, match=r"\[controller\] touchdown_deg is required: the robot presets' defaults"):
        build({}, **kw)
    ctrl = {"touchdown_deg": [25.0], "torque": [2.0], "sweep_limit_deg": [0.0]}
    with pytest.raises(ValueError, match=r"\[start\] state is required"):
        build({"controller": ctrl}, **kw)
    cfg = build({"controller": ctrl, "start": {"state": [1.0, 5.0]}}, **kw)
    assert cfg.params == {} and cfg.start == (1.0, 5.0) and cfg.controller.torque == (2.0,)
