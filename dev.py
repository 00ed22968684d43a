#!/usr/bin/env python3
"""Set up and run Tidehold on a machine that has only python3.

    python3 dev.py run [ARGS]   set up .venv, then start the SITL (tidehold-sitl ARGS)
    python3 dev.py test [ARGS]  set up .venv with the test tools, check the code (ruff, the import
                                contracts of docs/internals.md), then run the whole test suite (pytest ARGS)

Set-up is idempotent: the virtual environment is (re)installed only when pyproject.toml changed,
and the test set-up installs Debian's chromium for the browser tests when it is missing.
"""

import hashlib
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / "bin"
CHROMIUM = Path("/usr/bin/chromium")


def _run(*cmd: str | Path) -> None:
    subprocess.run([str(c) for c in cmd], check=True)


def ensure_venv(extras: str) -> None:
    """Create .venv and install the project (editable) with `extras`, if not done for this pyproject."""
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes() + extras.encode()).hexdigest()
    stamp = VENV / f".installed-{extras or 'base'}"
    if stamp.exists() and stamp.read_text() == digest:
        return
    if not (BIN / "python").exists():
        print("dev.py: creating .venv", flush=True)
        venv.create(VENV, with_pip=True)
    print(f"dev.py: installing tidehold[{extras}] into .venv", flush=True)
    _run(BIN / "python", "-m", "pip", "install", "--quiet", "--upgrade", "pip")
    target = f"{ROOT}[{extras}]" if extras else str(ROOT)
    _run(BIN / "python", "-m", "pip", "install", "--quiet", "-e", target)
    stamp.write_text(digest)


def ensure_chromium() -> None:
    """Install Debian's chromium for the browser tests (Playwright drives it and never downloads one)."""
    if CHROMIUM.exists():
        return
    if shutil.which("apt-get") is None or os.geteuid() != 0:
        sys.exit("dev.py: the browser tests need /usr/bin/chromium: install Debian's 'chromium' as root")
    print("dev.py: installing chromium (apt-get)", flush=True)
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    subprocess.run(["apt-get", "update", "-qq"], check=True, env=env)
    subprocess.run(["apt-get", "install", "-y", "-qq", "chromium"], check=True, env=env)


def check_code() -> None:
    """ruff and the import contracts (docs/internals.md): a finding stops the tests before they run."""
    for tool, *args in (("ruff", "check", "--quiet", "."), ("lint-imports", "--no-cache")):
        if subprocess.run([str(BIN / tool), *args]).returncode:
            sys.exit(f"dev.py: {tool} found problems (above); the tests did not run")


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("run", "test"):
        print(__doc__)
        return 2
    command, args = argv[0], argv[1:]
    # exec, not a child: Ctrl-C and SIGTERM then reach the SITL launcher (or pytest) directly.
    if command == "run":
        ensure_venv("report")
        os.execv(BIN / "tidehold-sitl", [str(BIN / "tidehold-sitl"), *args])
    ensure_venv("test")
    ensure_chromium()
    os.chdir(ROOT)
    check_code()
    os.execv(BIN / "python", [str(BIN / "python"), "-m", "pytest", *args])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
