"""MAVSDK-Python's own examples (vendored in tests/mavsdk_examples/, as upstream wrote them) run as real
subprocesses with the gRPC binding `mavsdk_grpc`, each starting its own mavsdk_server.

The examples listen on a fixed address (`udpin://0.0.0.0:14540`) and start mavsdk_server on a fixed gRPC port
(50051); `runnable` writes a copy with the changes docs/mavlink.md lists, and no others: the import name
(`mavsdk` is the native binding since 4.0, the gRPC one is imported as `mavsdk_grpc`), the SITL's API port for
14540, and a free gRPC port for `System()`."""

import contextlib
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from gcs_support import free_udp_port

EXAMPLES = Path(__file__).resolve().parent / "mavsdk_examples"


def runnable(name: str, api_port: int, directory: Path, rewrites: tuple = ()) -> Path:
    """Upstream's example `name` with the documented changes (and `rewrites`, pairs of old and new text),
    written into `directory`. Each change must find its text: an upstream that moved on fails here."""
    text = (EXAMPLES / name).read_text()
    grpc_port = free_udp_port(socket.SOCK_STREAM)
    changes = (
        ("from mavsdk", "from mavsdk_grpc"),
        (":14540", f":{api_port}"),
        ("System()", f"System(port={grpc_port})"),
        *rewrites,
    )
    for old, new in changes:
        assert old in text, f"{name}: {old!r} is not in the example"
        text = text.replace(old, new)
    path = directory / name
    path.write_text(text)
    return path


class Example:
    """One example running (in its own process group, which its mavsdk_server joins); its stdout and stderr
    read line by line as they come."""

    def __init__(self, name: str, api_port: int, directory: Path, rewrites: tuple = ()):
        self.name = name
        path = runnable(name, api_port, directory, rewrites)
        self.process = subprocess.Popen(
            [sys.executable, "-u", str(path)],
            cwd=directory,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self.output: list[str] = []
        self._lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.process.stdout:
            self._lines.put(line.rstrip("\n"))
        self._lines.put(None)  # end of output

    def _next(self, deadline: float) -> str | None:
        try:
            line = self._lines.get(timeout=max(deadline - time.monotonic(), 0.0))
        except queue.Empty:
            raise AssertionError(f"{self.name}: still running; its output:\n" + self.printed()) from None
        if line is not None:
            self.output.append(line)
        return line

    def expect(self, fragment: str, timeout_s: float) -> str:
        """The first line (from here on) containing `fragment`, printed within timeout_s."""
        deadline = time.monotonic() + timeout_s
        while (line := self._next(deadline)) is not None:
            if fragment in line:
                return line
        raise AssertionError(f"{self.name} ended without printing {fragment!r}:\n" + self.printed())

    def finish(self, timeout_s: float) -> list[str]:
        """Its own lines (not mavsdk_server's log) once it has exited 0, within timeout_s."""
        deadline = time.monotonic() + timeout_s
        while self._next(deadline) is not None:
            pass
        code = self.process.wait(max(deadline - time.monotonic(), 1.0))
        assert code == 0, f"{self.name} exited {code}:\n" + self.printed()
        return self.printed().splitlines()

    def printed(self) -> str:
        return "\n".join(line for line in self.output if not line.startswith("INFO:mavsdk_server:"))

    def close(self) -> None:
        """End the example and its mavsdk_server (done already when it exited by itself)."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait()
        self.process.stdout.close()

    def __enter__(self) -> "Example":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
