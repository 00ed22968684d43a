"""The uploaded mission kept in a file, so that it survives a reboot (PREFLIGHT_REBOOT_SHUTDOWN) as
ArduSub's does in its storage: the items as uploaded (without the home item), one JSON object a line."""

import dataclasses
import json
import os
from pathlib import Path

from autopilot.gcs_link.mission_items import Item

__all__ = ["load_items", "save_items"]


def save_items(path: Path, items: list[Item]) -> None:
    """Write `items` to `path` atomically (a crash never leaves half a mission)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(json.dumps(dataclasses.asdict(item)) + "\n" for item in items))
    os.replace(tmp, path)


def load_items(path: Path) -> tuple[list[Item], str]:
    """The items saved in `path` (none when it does not exist), and why it could not be read ("" when it
    could)."""
    path = Path(path)
    if not path.exists():
        return [], ""
    try:
        return [Item(**json.loads(line)) for line in path.read_text().splitlines() if line.strip()], ""
    except (ValueError, TypeError) as error:
        return [], f"{path.name}: not a saved mission ({error})"
