"""Vehicle presets are read whole and strictly, and the vehicle carries everything the rest of the code takes
from its preset: the control tuning, the drag of the current, the battery."""

import shutil

import numpy as np
import pytest

from autopilot.control import ControlSettings, make_controller
from sim.model.preset import PresetError
from sim.model.vehicle import PRESET_DIR, load_vehicle

ROV_TOML = (PRESET_DIR / "bluerov2-heavy.toml").read_text()


def rov_copy(tmp_path, text: str = ROV_TOML, name: str = "my-rov"):
    """`text` (bluerov2-heavy.toml) as `name`.toml in tmp_path, named `name`, its thrust table beside it."""
    shutil.copy(PRESET_DIR / "t200_16v.csv", tmp_path)
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace('name = "bluerov2-heavy"', f'name = "{name}"'))
    return path


def test_a_preset_loaded_from_a_file_flies_its_own_tuning(tmp_path):
    """A copy of bluerov2-heavy under another name flew paper-auv's tuning (continuous Riccati, R = 1e-4,
    c = 2.5): the tuning was re-read from the shipped preset of the vehicle's name, and there is none."""
    copy = load_vehicle(rov_copy(tmp_path))
    assert copy.name == "my-rov"
    settings = ControlSettings.for_vehicle(copy)
    assert settings == ControlSettings.for_vehicle(load_vehicle("bluerov2-heavy"))
    tuning = (settings.riccati, settings.r_weight, settings.smc_c, settings.position_leash_m)
    assert tuning == ("discrete", 1e-2, 0.25, 1.0)
    np.testing.assert_array_equal(
        make_controller("lqr", copy).K, make_controller("lqr", load_vehicle("bluerov2-heavy")).K
    )


def test_the_vehicle_carries_its_tuning_and_overrides_win():
    paper = load_vehicle("paper-auv")
    assert paper.control.design_current_ned_m_s == (0.5773502691896258,) * 3
    assert paper.control.paper_power_quirk is True
    settings = ControlSettings.for_vehicle(paper, r_weight=1e-3)
    assert (settings.r_weight, settings.riccati, settings.dt_s) == (1e-3, "continuous", 1.0)
    assert ControlSettings.for_vehicle(load_vehicle("bluerov2-heavy")).dt_s == 1 / 50


def test_paper_auv_drag_is_the_reference_constant_to_the_bit_and_the_rov_has_none():
    kappa = 0.5 * 1050 * 0.38 * np.array([np.pi / 4, 1.5, np.pi / 4])  # Get_real_model_compare.m:229-237
    assert load_vehicle("paper-auv").current_drag_n_per_m2_s2.tobytes() == kappa.tobytes()
    assert load_vehicle("bluerov2-heavy").current_drag_n_per_m2_s2 is None


def test_the_battery_is_the_rovs_and_the_paper_auv_has_none():
    battery = load_vehicle("bluerov2-heavy").battery
    assert (battery.capacity_mah, battery.full_voltage_v, battery.empty_voltage_v) == (18000.0, 16.8, 13.6)
    assert load_vehicle("paper-auv").battery is None


STRICT = [  # (text in bluerov2-heavy.toml, its replacement, what the refusal says)
    ("r_weight = 1e-2", "r_weight = 1e-2\nq_weight = 1.0", r"unknown 'q_weight' in \[control\]"),
    ("[battery]", "[batery]", r"unknown 'batery' \(known: "),
    ("time_constant_s = 0.1", 'time_constant_s = 0.1\nmodel = "t200"', r"unknown 'model' in \[thrusters\]"),
    ('coriolis = "fossen"', 'coriolis = "fossen"\ndrag = 1.0', r"unknown 'drag' in \[hydrodynamics\]"),
    ("depth_white_m = 0.002", "depth_white_mm = 2.0", r"unknown \[sensor_noise\] keys depth_white_mm"),
    ("r_weight = 1e-2", 'r_weight = "1e-2"', r"'r_weight' in \[control\] must be a number, not a string"),
    ("mass_kg = 13.5", 'mass_kg = "13.5"', r"'mass_kg' in \[rigid_body\] must be a number"),
    ("mass_kg = 13.5", "mass_kg = -13.5", r"'mass_kg' in \[rigid_body\] must be > 0"),
    ('riccati = "discrete"', 'riccati = "lyapunov"', r"'riccati' in \[control\] must be one of 'continuous'"),
    ("smc_rho = 0.5", "smc_rho = true", r"'smc_rho' in \[control\] must be a number, not a boolean"),
    ("position_leash_m = 1.0", "position_leash_m = nan", r"'position_leash_m' in \[control\] must be finite"),
    ("q_diag = [100.0, ", "q_diag = [", r"'q_diag' in \[control\] must have 12 weights, one per state"),
    ("r_g_m = [0.0, 0.0, 0.0]", "r_g_m = [0.0, 0.0]", r"'r_g_m' in \[rigid_body\] must have 3 numbers"),
    ("depth_white_m = 0.002", 'depth_white_m = "2 mm"', r"'depth_white_m' in \[sensor_noise\] must be a num"),
    ("control_rate_hz = 50.0", 'control_rate_hz = "50 Hz"', r"'control_rate_hz' must be a number, not a str"),
    ("mass_kg = 13.5", "#", r"missing 'mass_kg' in \[rigid_body\]"),
    ("hull_height_m = 0.254", "hull_height_m = 0.0", r"'hull_height_m' in \[rigid_body\] must be > 0"),
    ("hull_height_m = 0.254", "#", r"missing 'hull_height_m' in \[rigid_body\]"),
    ("capacity_mah = 18000.0\n", "", r"missing 'capacity_mah' in \[battery\]"),
    (
        "smc_c = 0.25",
        "smc_c = 0.25\ndesign_current_ned_m_s = [0.1, 0.0, 0.0]",
        r"'design_current_ned_m_s' in \[control\] needs current_drag_n_per_m2_s2 in \[hydrodynamics\]",
    ),
    (
        'pwm_thrust_table = "t200_16v.csv"',
        'pwm_thrust_table = "t100.csv"',
        r"'pwm_thrust_table' in \[thrusters\] 't100.csv' unreadable",
    ),
]


@pytest.mark.parametrize(("old", "new", "says"), STRICT, ids=[says for *_, says in STRICT])
def test_a_bad_key_type_or_value_is_refused_naming_the_file_and_the_key(tmp_path, old, new, says):
    assert old in ROV_TOML
    path = rov_copy(tmp_path, ROV_TOML.replace(old, new))
    with pytest.raises(PresetError, match=says) as refused:
        load_vehicle(path)
    assert str(refused.value).startswith(f"vehicle {path}: ")
    assert isinstance(refused.value, ValueError)  # what the command lines print in one line


def test_an_unknown_preset_name_is_a_preset_error():
    with pytest.raises(PresetError, match="unknown vehicle 'submarine'; presets: bluerov2-heavy, paper-auv"):
        load_vehicle("submarine")
