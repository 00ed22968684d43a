"""Small JSON state files that survive a crash: written atomically (temporary file, fsync, rename, fsync of
the directory), read back with every failure reported as one line naming the path, never a traceback."""

import json
import os
from pathlib import Path

__all__ = ["StateFileError", "read_json", "write_json"]


class StateFileError(Exception):
    """A state file that exists but cannot be used (unreadable, not JSON, a directory, truncated)."""


def write_json(path: Path, data, private: bool = False) -> None:
    """Replace `path` by `data` as JSON in one step: a crash leaves the old file or the new one, never half.

    private : readable by the owner only (a signing key)
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "w") as f:
        json.dump(data, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def read_json(path: Path):
    """The JSON in `path`; None when it does not exist; StateFileError (naming the path) when unusable."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as error:
        raise StateFileError(f"{path}: unreadable ({error.__class__.__name__})") from error
    try:
        return json.loads(text)
    except ValueError as error:
        raise StateFileError(f"{path}: not valid JSON (truncated or corrupt)") from error
