"""Sensor noise: the seeded model, the presets, the experiment runner and the sim process that apply it."""

import numpy as np
import pytest
from sitl_support import (
    autopilot_args,
    free_tcp_port,
    free_udp_port,
    read_csv,
    sim_args,
    start,
    stop_all,
    wait_until,
)

from autopilot.steplog import ERROR_COLUMNS
from sim.experiment.cli import main
from sim.experiment.run import run
from sim.launcher import child_commands, parse_args
from sim.model.sensor_noise import SensorNoise, SensorNoiseSpec
from sim.model.vehicle import load_vehicle
from sim.scenario import HOVER_TARGET, paper_scenario

BLUEROV2 = load_vehicle("bluerov2-heavy")
DT_S = 0.02
X12 = np.array([50.0, 50.0, 100.0, 0.1, -0.1, 1.0, 0.2, 0.0, -0.1, 0.0, 0.01, 0.0])


def measurements(spec: SensorNoiseSpec, seed: int, steps: int) -> np.ndarray:
    noise = SensorNoise(spec, DT_S, seed)
    return np.array([noise.measure(X12) for _ in range(steps)]) - X12


def test_same_seed_same_measurements_bit_for_bit_and_another_seed_others():
    first, again = measurements(BLUEROV2.sensor_noise, 3, 500), measurements(BLUEROV2.sensor_noise, 3, 500)
    np.testing.assert_array_equal(first, again)
    assert np.abs(first - measurements(BLUEROV2.sensor_noise, 4, 500)).min() > 0


def test_white_noise_has_the_specified_deviation_and_no_mean():
    white = BLUEROV2.sensor_noise.white_std
    noise = measurements(SensorNoiseSpec(white, np.zeros(12)), 1, 20000)
    np.testing.assert_allclose(noise.std(axis=0), white, rtol=0.03)  # 20000 samples: std within ~1.5 %
    assert np.all(np.abs(noise.mean(axis=0)) < 4 * white / np.sqrt(20000))


def test_bias_walks_with_the_specified_density():
    walk = BLUEROV2.sensor_noise.bias_walk
    bias = measurements(SensorNoiseSpec(np.zeros(12), walk), 2, 20000)
    steps = np.diff(bias, axis=0)
    np.testing.assert_allclose(steps.std(axis=0), walk * np.sqrt(DT_S), rtol=0.03)
    assert np.all(np.abs(bias[0]) <= 5 * walk * np.sqrt(DT_S))  # it starts from zero


def test_no_noise_measures_exactly():
    noise = SensorNoise(SensorNoiseSpec.none(), DT_S, 1)
    assert noise.measure(X12) is X12


def test_presets_bluerov2_has_data_sheet_noise_paper_auv_none():
    spec = BLUEROV2.sensor_noise
    assert spec.white_std[2] == 0.002  # Bar30: 2 mm depth resolution
    assert spec.white_std[6:9].tolist() == [0.005] * 3  # DVL
    assert spec.white_std[9:].tolist() == [3.5e-4] * 3  # ICM-20602 over 25 Hz
    assert load_vehicle("paper-auv").sensor_noise.is_zero


def test_a_preset_with_an_unknown_or_negative_noise_is_refused():
    with pytest.raises(ValueError, match="unknown \\[sensor_noise\\] keys depth_white_cm"):
        SensorNoiseSpec.from_table({"depth_white_cm": 0.2})
    with pytest.raises(ValueError, match="finite and ≥ 0"):
        SensorNoiseSpec.from_table({"depth_white_m": -1.0})


def test_paper_auv_with_preset_noise_is_the_exact_run():
    scenario = paper_scenario("constant", 1)
    exact, preset = run(scenario, "smc"), run(paper_scenario("constant", 1), "smc", sensor_noise_seed=1)
    np.testing.assert_array_equal(preset.table, exact.table)


def test_the_controller_sees_the_measured_state_and_the_run_keeps_the_truth():
    """On bluerov2-heavy the error the controller records is its measured body velocity (the target is at
    rest; the position error is leashed to 1 m, so it is not the measured position)."""
    scenario = paper_scenario("constant", 1, vehicle="bluerov2-heavy")
    noisy = run(scenario, "lqr", "nonlinear", sensor_noise_seed=5)
    velocity_noise = noisy.columns(ERROR_COLUMNS[6:9]) - noisy.true_x12[:, 6:9]
    std = velocity_noise.std(axis=0)
    assert np.all((std > 0.004) & (std < 0.008))  # DVL: 5 mm/s
    exact = run(paper_scenario("constant", 1, vehicle="bluerov2-heavy"), "lqr", "nonlinear")
    np.testing.assert_array_equal(exact.columns(ERROR_COLUMNS[6:]), exact.true_x12[:, 6:])
    # the noise moves the vehicle a little, not away
    assert np.abs(noisy.true_x12[-1, :3] - exact.true_x12[-1, :3]).max() < 0.05


def test_the_paper_command_flies_with_preset_sensor_noise(tmp_path):
    args = ["paper", "--vehicle", "bluerov2-heavy", "--controllers", "lqr", "--scenario", "constant"]
    assert main([*args, "--out", str(tmp_path / "off")]) == 0
    assert main([*args, "--out", str(tmp_path / "preset"), "--sensor-noise", "preset", "--seed", "2"]) == 0
    off, preset = (read_csv(tmp_path / name / "lqr.csv")[1] for name in ("off", "preset"))
    velocity = slice(2 + 6, 2 + 9)  # e_u, e_v, e_w after step and t
    assert 0.003 < (preset[:, velocity] - off[:, velocity]).std() < 0.05
    assert "the controllers saw the measured state" in (tmp_path / "preset" / "report.md").read_text()


def test_the_launcher_passes_sensor_noise_to_the_sim():
    sim = child_commands(
        parse_args(["--vehicle", "bluerov2-heavy", "--sensor-noise", "preset", "--headless"])
    )["sim"]
    assert sim[sim.index("--sensor-noise") + 1] == "preset"


@pytest.mark.slow
def test_the_sim_process_sends_the_models_measurements(tmp_path):
    """tidehold-sim --sensor-noise preset: the autopilot's error is the model's measurement of the truth
    (plant.csv) minus the target, to ODOMETRY's float32, in attitude and body velocity (the position error
    is leashed to 1 m)."""
    sim_port, zenoh_port, steps = free_udp_port(), free_tcp_port(), 200
    extra = (
        "--vehicle",
        "bluerov2-heavy",
        "--scenario",
        "hover-current",
        "--seed",
        "7",
        "--sensor-noise",
        "preset",
    )
    sim = start("sim", *sim_args(sim_port, tmp_path, zenoh_port, *extra, "--duration", str(steps * DT_S)))
    autopilot = start(
        "autopilot",
        *autopilot_args(sim_port, tmp_path, HOVER_TARGET[:3], zenoh_port, "--vehicle", "bluerov2-heavy"),
    )
    try:
        wait_until(lambda: sim.poll() is not None, 120.0, "the sim's end", (autopilot,))
        assert sim.returncode == 0
    finally:
        stop_all(sim, autopilot)
    header, truth = read_csv(tmp_path / "plant.csv")
    steps_header, seen = read_csv(tmp_path / "steps.csv")
    true_x12 = truth[:, header.index("x") : header.index("r") + 1]
    noise = SensorNoise(BLUEROV2.sensor_noise, DT_S, 7)
    measured = np.array([noise.measure(x) for x in true_x12])
    error = seen[:, [steps_header.index(c) for c in ERROR_COLUMNS[3:]]]
    n = min(len(error), len(measured))
    assert n >= steps - 1
    np.testing.assert_allclose(
        error[:n], measured[:n, 3:], atol=1e-5
    )  # target: level, heading north, at rest
    assert np.abs(error[:n] - true_x12[:n, 3:]).max() > 1e-3  # it is noisy
