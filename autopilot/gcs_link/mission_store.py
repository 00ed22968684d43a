"""The mission kept across restarts: the items as uploaded, in `<state dir>/mission.json`, written
atomically after every accepted upload or clear (`sim.wire.state_file`). A restarted autopilot loads them
into its core again (checked as an upload is: an item it would refuse now, e.g. outside a fence made
smaller, drops the whole mission) and holds where it is, unless it was flying it in AUTO and AUTO_RESUME is
1: then it enters AUTO again at the waypoint it was flying to (`progress.json`, written on every mode or
waypoint change), still disarmed unless armed otherwise."""

import dataclasses
from pathlib import Path

from sim.wire.mission_items import Item
from sim.wire.state_file import StateFileError, read_json, write_json

__all__ = ["MissionStore"]

FILE_NAME = "mission.json"
PROGRESS_FILE_NAME = "progress.json"


class MissionStore:
    """Where one vehicle's mission is kept (state_dir None: not kept)."""

    def __init__(self, state_dir: Path | None):
        self.path = None if state_dir is None else Path(state_dir) / FILE_NAME
        self.progress_path = None if state_dir is None else Path(state_dir) / PROGRESS_FILE_NAME
        self._progress = None

    def save(self, items: list[Item]) -> str | None:
        """Keep `items`; why they could not be kept, or None."""
        if self.path is None:
            return None
        try:
            write_json(self.path, [dataclasses.astuple(item) for item in items])
        except OSError as error:
            return f"mission not kept: {error.strerror or error}"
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

    def load(self) -> tuple[list[Item], str | None]:
        """The saved items ([] when none), and a warning naming the file when it was unusable."""
        if self.path is None:
            return [], None
        try:
            data = read_json(self.path)
        except StateFileError as error:
            return [], f"{error}; no mission loaded"
        if data is None:
            return [], None
        try:
            items = [
                Item(int(f), int(c), *map(float, p), int(x), int(y), float(z), int(a))
                for f, c, *p, x, y, z, a in data
            ]
        except (TypeError, ValueError):
            return [], f"{self.path}: malformed mission, not loaded"
        return items, None
