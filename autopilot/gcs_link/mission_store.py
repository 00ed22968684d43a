"""The mission, the fence and the rally points kept across restarts: the items as uploaded, in `<state
dir>/mission.json`, `fence.json`, `rally.json`, written atomically after every accepted upload or clear
(`sim.wire.state_file`). A restarted autopilot installs the fence and rally points again, then the mission
(each checked as an upload is: an item it would refuse now, e.g. outside a fence made smaller, drops the
whole list) and holds where it is, unless it was flying it in AUTO and AUTO_RESUME is 1: then it enters AUTO
again at the waypoint it was flying to (`progress.json`, written on every mode or waypoint change), still
disarmed unless armed otherwise."""

import dataclasses
from pathlib import Path

from sim.wire.mission_items import FENCE, MISSION, RALLY, Item
from sim.wire.state_file import StateFileError, read_json, write_json

__all__ = ["MissionStore"]

FILE_NAMES = {MISSION: "mission.json", FENCE: "fence.json", RALLY: "rally.json"}
LIST_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally points"}
PROGRESS_FILE_NAME = "progress.json"


class MissionStore:
    """Where one vehicle's mission, fence and rally points are kept (state_dir None: not kept)."""

    def __init__(self, state_dir: Path | None):
        self.state_dir = None if state_dir is None else Path(state_dir)
        self.progress_path = None if state_dir is None else self.state_dir / PROGRESS_FILE_NAME
        self._progress = None

    def path(self, mission_type: int = MISSION) -> Path | None:
        return None if self.state_dir is None else self.state_dir / FILE_NAMES[mission_type]

    def save(self, items: list[Item], mission_type: int = MISSION) -> str | None:
        """Keep `items` as the list `mission_type`; why they could not be kept, or None."""
        path = self.path(mission_type)
        if path is None:
            return None
        try:
            write_json(path, [dataclasses.astuple(item) for item in items])
        except OSError as error:
            return f"{LIST_NAMES[mission_type]} not kept: {error.strerror or error}"
        return None

    def save_progress(self, auto: bool, current: int) -> str | None:
        """Keep whether the mission is being flown in AUTO and its current waypoint; why not, or None."""
        if self.progress_path is None or (auto, current) == self._progress:
            return None
        try:
            write_json(self.progress_path, {"auto": auto, "current": current})
        except OSError as error:
            return f"mission progress not kept: {error.strerror or error}"
        self._progress = (auto, current)
        return None

    def load_progress(self) -> tuple[bool, int]:
        """(was in AUTO, current waypoint) as saved; (False, 0) when none or unusable."""
        if self.progress_path is None:
            return False, 0
        try:
            data = read_json(self.progress_path) or {}
            return bool(data.get("auto", False)), int(data.get("current", 0))
        except (StateFileError, AttributeError, TypeError, ValueError):
            return False, 0

    def load(self, mission_type: int = MISSION) -> tuple[list[Item], str | None]:
        """The saved items of the list `mission_type` ([] when none), and a warning naming the file when it
        was unusable."""
        path, name = self.path(mission_type), LIST_NAMES[mission_type]
        if path is None:
            return [], None
        try:
            data = read_json(path)
        except StateFileError as error:
            return [], f"{error}; no {name} loaded"
        if data is None:
            return [], None
        try:
            items = [
                Item(int(f), int(c), *map(float, p), int(x), int(y), float(z), int(a))
                for f, c, *p, x, y, z, a in data
            ]
        except (TypeError, ValueError):
            return [], f"{path}: malformed {name}, not loaded"
        return items, None
