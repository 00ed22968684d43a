"""QGroundControl's mission text format (`QGC WPL 110`), read into and written from mission items.

One item a line, tab-separated: index, current, frame, command, param1..param4, x (latitude [deg] or north
[m]), y (longitude [deg] or east [m]), z, autocontinue. The items are `autopilot.gcs_link.mission_items.Item`,
as MISSION_ITEM_INT carries them (x, y scaled by the frame: degE7, or m × 1e4).
"""

import math
from pathlib import Path

from sim.wire.mission_items import Item, xy_scale

__all__ = ["HEADER", "read", "write"]

HEADER = "QGC WPL 110"
INT32_MAX = 2**31 - 1  # MISSION_ITEM_INT's x, y
FLOAT32_MAX = 3.4028234e38  # its params and z


def read(path: Path) -> list[Item]:
    """The items of a WPL 110 file (ValueError naming the line when it is not one)."""
    try:
        text = Path(path).read_text()
    except UnicodeDecodeError as error:
        raise ValueError("not a mission file: not text") from error
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines or lines[0].strip() != HEADER:
        raise ValueError(f"not a mission file: the first line must be {HEADER!r}")
    items = []
    for n, line in enumerate(lines[1:], 2):
        fields = line.split()
        if len(fields) != 12:
            raise ValueError(f"line {n}: expected 12 fields, found {len(fields)}")
        try:
            index, _current, frame, command = (int(f) for f in fields[:4])
            p1, p2, p3, p4, x, y, z = (float(f) for f in fields[4:11])
            autocontinue = int(fields[11])
        except ValueError as error:
            raise ValueError(f"line {n}: {error}") from error
        if index != len(items):
            raise ValueError(f"line {n}: index {index}, expected {len(items)}")
        if not all(math.isfinite(v) for v in (x, y, z)):
            raise ValueError(f"line {n}: position not finite")
        if not (0 <= frame <= 255 and 0 <= command <= 65535 and 0 <= autocontinue <= 255):
            raise ValueError(f"line {n}: frame, command or autocontinue out of range")
        if any(abs(v) > FLOAT32_MAX for v in (p1, p2, p3, p4, z)):
            raise ValueError(f"line {n}: a parameter or z beyond float32")
        s = xy_scale(frame)
        if max(abs(x * s), abs(y * s)) > INT32_MAX:
            raise ValueError(f"line {n}: position out of range for frame {frame}")
        items.append(Item(frame, command, p1, p2, p3, p4, round(x * s), round(y * s), z, autocontinue))
    return items


def write(path: Path, items: list[Item], current_seq: int = 0) -> None:
    """Write `items` as a WPL 110 file, item `current_seq` marked current."""
    rows = [HEADER]
    for i, it in enumerate(items):
        s = xy_scale(it.frame)
        numbers = "\t".join(
            f"{v:.8f}" for v in (it.param1, it.param2, it.param3, it.param4, it.x / s, it.y / s, it.z)
        )
        rows.append(f"{i}\t{int(i == current_seq)}\t{it.frame}\t{it.command}\t{numbers}\t{it.autocontinue}")
    Path(path).write_text("\n".join(rows) + "\n")
