"""Bad flags and files: one line naming the problem and a non-zero exit, never a traceback or a hang; Ctrl-C
during start-up as clean as afterwards. Real processes, as a user would run them."""

import signal
import subprocess
import sys

import pytest
from sitl_support import ROOT, free_udp_port

from sim.wire.ports import GCS, HIL

TIMEOUT_S = 60


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    (d / "incomplete.toml").write_text('name = "half"\nsource = "nowhere"\n')
    (d / "garbled.toml").write_text("name = \n[[[")
    (d / "a-file").write_text("not a directory\n")
    (d / "far.waypoints").write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1e12\t8\t0\t1\n")
    (d / "frame.waypoints").write_text("QGC WPL 110\n0\t1\t300\t16\t0\t0\t0\t0\t47\t8\t0\t1\n")
    (d / "binary.waypoints").write_bytes(b"\xff\xfe\x00junk")
    (d / "dir.waypoints").mkdir()
    paper = (ROOT / "sim" / "model" / "vehicles" / "paper-auv.toml").read_text()
    (d / "unknown-key.toml").write_text(paper.replace("r_weight = 1e-4", "r_weight = 1e-4\nq_weight = 1.0"))
    (d / "wrong-type.toml").write_text(paper.replace("mass_kg = 4825.0", 'mass_kg = "4825 kg"'))
    return d


UNKNOWN_KEY = "unknown-key.toml: unknown 'q_weight' in [control]"
WRONG_TYPE = "wrong-type.toml: 'mass_kg' in [rigid_body] must be a number, not a string"
PRESET_CASES = [  # every command line that takes --vehicle: exit 2, one line naming the file and the key
    *(
        ((module, "--vehicle", "{d}/unknown-key.toml"), UNKNOWN_KEY)
        for module in ("autopilot", "sim", "sim.launcher")
    ),
    (("autopilot", "--vehicle", "{d}/wrong-type.toml"), WRONG_TYPE),
]
CASES = [
    *PRESET_CASES,
    (("autopilot", "--sysid", "300"), "system ids are 1..255"),
    (("autopilot", "--sysid", "0"), "system ids are 1..255"),
    (("autopilot", "--instance", "7000"), "--instance 7000"),
    (("autopilot", "--sysid", "1", "--instance", "7000"), f"--sim-port {HIL.of(7000)} (moved by --instance"),
    (
        ("autopilot", "--sysid", "1", "--sim-port", "4560", "--instance", "2600"),
        f"--gcs-port {GCS.of(2600)} (moved by --instance 2600)",
    ),
    (("autopilot", "--sim-port", "70000"), "ports are 1..65535"),
    (("autopilot", "--gcs-port", "-1"), "--gcs-port -1"),
    (("autopilot", "--log", "{d}/a-file"), "not a directory"),
    (("autopilot", "--param-file", "{d}"), "unreadable"),
    (("autopilot", "--vehicle", "{d}/incomplete.toml"), "missing 'rigid_body'"),
    (("autopilot", "--vehicle", "{d}/garbled.toml"), "not TOML"),
    (("autopilot", "--vehicle", "{d}/absent.toml"), "No such file"),
    (("sim", "--port", "70000"), "ports are 0..65535"),
    (("sim", "--instance", "7000"), f"--port {HIL.of(7000)} (moved by --instance 7000)"),
    (("sim", "--log", "{d}/a-file"), "not a directory"),
    (("sim", "--vehicle", "{d}/incomplete.toml"), "missing"),
    (("sim", "--depth-sensor-fails-at", "-5"), "--depth-sensor-fails-at '-5': not a finite number > 0 [s]"),
    (("sim.launcher", "--depth-sensor-fails-at", "nan"), "--depth-sensor-fails-at 'nan': not a finite"),
    (("sim.launcher", "--sysid", "300"), "system ids are 1..255"),
    (("sim.launcher", "--instance", "7000"), "--instance 7000"),
    (("sim.launcher", "--web-port", "65536"), "ports are 1..65535"),
    (("sim.launcher", "--log", "{d}/a-file"), "not a directory"),
    (("sim.launcher", "--impair-hil", "loss=2"), "a probability"),
    (("sim.launcher", "--impair-hil", "lag=5"), "known are"),
    (("gcs", "mission", "upload", "{d}/far.waypoints"), "out of range"),
    (("gcs", "mission", "upload", "{d}/frame.waypoints"), "out of range"),
    (("gcs", "mission", "upload", "{d}/binary.waypoints"), "not text"),
    (("gcs", "mission", "upload", "{d}/dir.waypoints"), "directory"),
]


@pytest.fixture(scope="module")
def outcomes(files) -> dict:
    """Every case's (exit code, stderr), the processes run side by side (each is mostly its imports)."""
    running = {
        args: subprocess.Popen(
            [sys.executable, "-m", *(a.format(d=files) for a in args)],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for args, _ in CASES
    }
    done = {}
    for args, p in running.items():
        err = p.communicate(timeout=TIMEOUT_S)[1]
        done[args] = (p.returncode, err)
    return done


@pytest.mark.parametrize(("args", "says"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_a_bad_flag_or_file_gives_one_line_and_a_non_zero_exit(outcomes, args, says):
    code, err = outcomes[args]
    lines = err.strip().splitlines()
    assert code != 0 and "Traceback" not in err
    assert len(lines) == 1 and says in lines[0], err


@pytest.mark.parametrize(("args", "says"), PRESET_CASES, ids=[" ".join(a) for a, _ in PRESET_CASES])
def test_a_bad_preset_is_a_usage_error(outcomes, args, says):
    assert outcomes[args][0] == 2


@pytest.mark.parametrize("module", ["autopilot", "sim"])
def test_ctrl_c_during_start_up_is_clean(module):
    port = str(free_udp_port())
    autopilot = ["--sim-port", port, "--gcs-port", "0", "--api-port", "0"]
    ports = ["--port", port] if module == "sim" else autopilot
    process = subprocess.Popen(
        [sys.executable, "-m", module, *ports], cwd=ROOT, stderr=subprocess.PIPE, text=True
    )
    process.send_signal(signal.SIGINT)  # at once: somewhere in the imports and set-up
    _, err = process.communicate(timeout=TIMEOUT_S)
    assert "Traceback" not in err and process.returncode in (0, 130, -signal.SIGINT), err
