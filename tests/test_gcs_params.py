"""The parameter registry (definitions, validation, persistence, applying to a real AutopilotCore), and
persistence across a restart of the real autopilot process."""

import math

import pytest
from gcs_support import Client, Sitl, mavlink

from autopilot.core import AutopilotCore
from autopilot.params import Params, apply_params, params_for_core
from sim.model.vehicle import load_vehicle
from sim.wire.names import CONTROLLERS


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("bluerov2-heavy")


@pytest.fixture
def core(vehicle):
    return AutopilotCore(vehicle, "lqr")


def test_names_fit_mavlink_and_keep_their_order(core):
    params, _ = params_for_core(core)
    names = [d.name for d in params.defs]
    assert len(names) == len(set(names)) and all(len(n) <= 16 for n in names)
    assert names[:2] == ["CTRL_TYPE", "CTRL_BLEND_S"] and params.index("LQR_Q_X") == 2
    assert params.value("LQR_R") == core.settings.r_weight
    assert CONTROLLERS[int(params.value("CTRL_TYPE"))] == "lqr"


@pytest.mark.parametrize(
    "value, reason",
    [
        (math.nan, "not finite"),
        (math.inf, "not finite"),
        (-1.0, "out of range"),
        (1e12, "out of range"),
        ("x", "not a number"),
    ],
)
def test_refused_values_change_nothing(core, value, reason):
    params, _ = params_for_core(core)
    before = params.value("SMC_RHO")
    assert reason in params.set("SMC_RHO", value)
    assert params.value("SMC_RHO") == before


def test_coc_floor_zero_is_refused(core):
    """A zero floor would divide coc's |d̂| by a zero spread on a quiet axis and fault the controller."""
    params, _ = params_for_core(core)
    before = params.value("COC_FLOOR")
    assert "out of range" in params.set("COC_FLOOR", 0.0)
    assert params.value("COC_FLOOR") == before


def test_integer_parameters_take_whole_numbers_only(core):
    params, _ = params_for_core(core)
    assert "whole" in params.set("CTRL_TYPE", 1.5)
    assert params.set("CTRL_TYPE", 2) == "" and params.controller() == "coc-paper"
    assert "unknown" in params.check("NOPE", 1)


def test_saved_values_reload_and_bad_lines_are_reported(core, vehicle, tmp_path):
    path = tmp_path / "tidehold.parm"
    params, _ = params_for_core(core, path)
    assert params.set("SMC_RHO", 0.7) == "" and params.set("WP_RADIUS_M", 1.25) == ""
    assert "SMC_RHO 0.7" in path.read_text()
    path.write_text(path.read_text() + "BOGUS 1\nSMC_C nan\nLQR_R\n")
    fresh = AutopilotCore(vehicle, "lqr")
    reloaded, warnings = params_for_core(fresh, path)
    assert reloaded.value("SMC_RHO") == 0.7 and fresh.settings.smc_rho == 0.7
    assert fresh.default_acceptance_radius_m == 1.25
    assert len(warnings) == 3 and reloaded.value("SMC_C") == fresh.settings.smc_c


def test_applying_tuning_resolves_the_core_and_a_refusal_reports_why(core):
    params, _ = params_for_core(core)
    params.set("LQR_Q_X", 400.0)
    assert apply_params(params, core, ["LQR_Q_X"]) == ""
    assert core.settings.q_diag[0] == 400.0
    for axis in ("X", "Y", "Z", "ROLL", "PITCH", "YAW", "U", "V", "W", "P", "Q", "R"):
        params.set(f"LQR_Q_{axis}", 0.0)  # Q = 0: the core's gain check refuses it
    settings = core.settings
    assert apply_params(params, core, ["LQR_Q_X"]) != ""
    assert core.settings == settings


def test_registry_rejects_long_names():
    from autopilot.params import ParamDef

    with pytest.raises(ValueError):
        Params([ParamDef("A_NAME_LONGER_THAN_16", 0, 0, 1)])


def test_parameters_persist_across_an_autopilot_restart(tmp_path):
    path = tmp_path / "vehicle.parm"
    with Sitl(autopilot_args=("--param-file", str(path))) as sitl:
        c = Client(sitl.gcs_port)
        c.mav.param_set_send(c.sysid, 1, b"SMC_RHO", 0.65, mavlink.MAV_PARAM_TYPE_REAL32)
        assert c.wait("PARAM_VALUE", lambda m: m.param_id == "SMC_RHO").param_value == pytest.approx(0.65)
        c.mav.param_set_send(c.sysid, 1, b"CTRL_TYPE", 1, mavlink.MAV_PARAM_TYPE_INT32)
        assert c.wait("PARAM_VALUE", lambda m: m.param_id == "CTRL_TYPE").param_value == 1
        c.close()
        sitl.stop_autopilot()
        sitl.start_autopilot()
        c = Client(sitl.gcs_port)
        for name, value in (("SMC_RHO", 0.65), ("CTRL_TYPE", 1)):
            c.mav.param_request_read_send(c.sysid, 1, name.encode(), -1)
            assert c.wait("PARAM_VALUE", lambda m, n=name: m.param_id == n).param_value == pytest.approx(
                value
            )
        c.close()


def test_saved_thrust_limits_apply_at_the_next_start(vehicle, tmp_path):
    from autopilot.gcs_link.options import with_saved_thrust_limits

    path = tmp_path / "limits.parm"
    assert with_saved_thrust_limits(vehicle, path) is vehicle  # no file: the preset's
    path.write_text("THR_MAX_N 20\n")
    limited = with_saved_thrust_limits(vehicle, path)
    assert list(limited.thrusters.max_thrust_n) == [20.0] * 8
    assert list(limited.thrusters.min_thrust_n) == list(vehicle.thrusters.min_thrust_n)
