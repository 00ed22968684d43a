"""What a restarted autopilot keeps with `--state-dir`: the mission, the fence and the rally points (written
atomically on every accepted upload, read back at start, the vehicle holding rather than resuming AUTO; the
fence kept by the mission uploaded after the restart), and a corrupt or invalid state file is reported with
its path while the vehicle starts on defaults. Real autopilot processes, driven by the project's own client
(`gcs.client`) and, for the fence and rally lists it does not speak, a raw pymavlink one."""

from gcs_support import (
    FENCE,
    RALLY,
    Client,
    Sitl,
    download_list,
    item_fields,
    list_item,
    mavlink,
    square_fence,
    upload_list,
    vehicle_link,
)

from sim.wire.mission_items import Item
from sim.wire.names import Mode

WAYPOINTS = [(2.0, 0.0, 10.0), (2.0, 3.0, 12.0)]
AUTO = 3  # ArduSub custom mode
WAYPOINT, LOCAL, GLOBAL = mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_GLOBAL
MISSION = [Item(GLOBAL, WAYPOINT, 0, 0, 0, 0, 0, 0, 0)] + [  # the home item, then 0.5 m radius waypoints
    Item(LOCAL, WAYPOINT, 0, 0.5, 0, 0, round(n * 1e4), round(e * 1e4), d) for n, e, d in WAYPOINTS
]


def waypoints(items: list[Item]) -> list[tuple[float, float, float]]:
    """The waypoints after the home item."""
    return [(i.x / 1e4, i.y / 1e4, i.z) for i in items[1:]]


def test_the_mission_survives_a_restart_and_the_vehicle_holds(tmp_path):
    sitl = Sitl(autopilot_args=("--state-dir", str(tmp_path)))
    sitl.start_autopilot()
    try:
        with vehicle_link(sitl.gcs_port) as (link, v):
            assert link.mission_upload(v.sysid, MISSION).code == mavlink.MAV_MISSION_ACCEPTED
    finally:
        err = sitl.stop_autopilot()
    assert (tmp_path / "mission.json").exists(), err
    assert not (tmp_path / ".mission.json.tmp").exists()

    sitl.start_autopilot()
    try:
        with vehicle_link(sitl.gcs_port) as (link, v):
            assert waypoints(link.mission_download(v.sysid)[0]) == WAYPOINTS
            assert v.custom_mode != AUTO  # it holds
    finally:
        err = sitl.stop_autopilot()
    assert "mission of 2 items restored; holding, AUTO not resumed" in err


def test_a_corrupt_state_file_is_reported_with_its_path_and_the_vehicle_starts_on_defaults(tmp_path):
    (tmp_path / "mission.json").write_bytes(b"\x00\x01 not json")
    (tmp_path / "signing.json").mkdir()  # not even a file
    sitl = Sitl(autopilot_args=("--state-dir", str(tmp_path)))
    sitl.start_autopilot()
    try:
        with vehicle_link(sitl.gcs_port) as (link, v):
            assert waypoints(link.mission_download(v.sysid)[0]) == []
            assert link.arm(v.sysid, False).code == mavlink.MAV_RESULT_ACCEPTED
    finally:
        err = sitl.stop_autopilot()
    assert f"{tmp_path / 'mission.json'}: not valid JSON" in err
    assert f"{tmp_path / 'signing.json'}: unreadable" in err
    assert "Traceback" not in err


def test_a_vehicle_restarted_in_auto_resumes_only_when_auto_resume_says_so(tmp_path):
    for resume in (0, 1):
        state = tmp_path / f"resume-{resume}"
        state.mkdir()
        (state / "params.parm").write_text(f"AUTO_RESUME {resume}\n")
        flags = ("--state-dir", str(state), "--param-file", str(state / "params.parm"), "--controller", "lqr")
        with Sitl(autopilot_args=flags) as sitl:
            try:
                with vehicle_link(sitl.gcs_port) as (link, v):
                    assert link.wait(v.sysid, "LOCAL_POSITION_NED", 30) is not None
                    assert link.mission_upload(v.sysid, MISSION).code == mavlink.MAV_MISSION_ACCEPTED
                    assert link.set_mode(v.sysid, Mode.AUTO).code == mavlink.MAV_RESULT_ACCEPTED
                    assert link.wait_state(v.sysid, lambda s: s.custom_mode == AUTO, 5)
            finally:
                sitl.stop_autopilot()
            sitl.start_autopilot()
            try:
                with vehicle_link(sitl.gcs_port) as (link, v):
                    assert link.wait(v.sysid, "LOCAL_POSITION_NED", 30) is not None
                    heartbeat = link.wait(v.sysid, "HEARTBEAT", 5)  # one sent after the sim's state flowed
                    assert heartbeat is not None
                    mode = heartbeat.custom_mode
            finally:
                err = sitl.stop_autopilot()
        assert (mode == AUTO) == bool(resume)
        said = "resuming AUTO at item 1" if resume else "holding, AUTO not resumed"
        assert said in err


def test_the_fence_and_rally_points_survive_a_restart_and_the_fence_still_holds(tmp_path):
    sitl = Sitl(autopilot_args=("--state-dir", str(tmp_path)))
    sitl.start_autopilot()
    c = Client(sitl.gcs_port)
    try:
        fence = square_fence(c, 0, -20, -20, 40)
        rally = [list_item(c, 0, mavlink.MAV_CMD_NAV_RALLY_POINT, 5, 5, frame=6, z=-3.0, mission_type=RALLY)]
        assert upload_list(c, fence, FENCE).type == mavlink.MAV_MISSION_ACCEPTED
        assert upload_list(c, rally, RALLY).type == mavlink.MAV_MISSION_ACCEPTED
    finally:
        c.close()
        sitl.stop_autopilot()
    assert (tmp_path / "fence.json").exists() and (tmp_path / "rally.json").exists()

    sitl.start_autopilot()
    c = Client(sitl.gcs_port)
    try:
        assert item_fields(download_list(c, FENCE)) == item_fields(fence)
        assert item_fields(download_list(c, RALLY)) == item_fields(rally)
        beyond = [item.message((c.sysid, 1), seq, False) for seq, item in enumerate(MISSION)]
        beyond[2] = list_item(c, 2, mavlink.MAV_CMD_NAV_WAYPOINT, 30, 0, frame=6, z=-10.0, mission_type=0)
        c.statustexts.clear()
        assert upload_list(c, beyond, 0).type == mavlink.MAV_MISSION_INVALID_PARAM5_X
        assert c.wait_text("Mission item 2") == "Mission item 2: outside polygon #0"
    finally:
        c.close()
        err = sitl.stop_autopilot()
    assert "fence of 4 items restored" in err and "rally points of 1 item restored" in err


def test_a_corrupt_or_invalid_fence_file_is_reported_and_the_vehicle_starts_with_none(tmp_path):
    vertex = [0, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 2, 0, 0, 0, 470000000, 80000000, 0, 1]
    (tmp_path / "fence.json").write_text(f"[{vertex}]")  # a polygon of 2 vertices, one of them missing
    (tmp_path / "rally.json").write_text("[[0, 5100")  # truncated
    sitl = Sitl(autopilot_args=("--state-dir", str(tmp_path)))
    sitl.start_autopilot()
    c = Client(sitl.gcs_port)
    try:
        assert download_list(c, FENCE) == [] and download_list(c, RALLY) == []
    finally:
        c.close()
        err = sitl.stop_autopilot()
    assert "saved fence refused now (item 0: 2 vertices, < 3): not loaded" in err
    assert f"{tmp_path / 'rally.json'}: not valid JSON (truncated or corrupt); no rally points loaded" in err
    assert "Traceback" not in err
