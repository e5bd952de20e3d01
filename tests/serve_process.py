"""`mimika serve` as users run it, a real subprocess on a free port, for the server tests."""

from __future__ import annotations

import http.client
import os
import re
import signal
import subprocess
import sys
import time
from urllib.parse import urlsplit

from conftest import ROOT


class ServeProcess:
    """Started with `args` (and `env` added to the environment); `url` once it listens."""

    def __init__(self, *args: str, env: dict[str, str] | None = None, timeout: float = 60) -> None:
        command = [sys.executable, "-m", "mimika.pipeline", "serve", "--port", "0", *args]
        self.process = subprocess.Popen(
            command,
            cwd=ROOT,
            env={**os.environ, **(env or {})},
            stderr=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            text=True,
        )
        assert self.process.stderr is not None
        self.log: list[str] = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            line = self.process.stderr.readline()
            if not line:
                break
            self.log.append(line)
            found = re.search(r"listening on (ws://127\.0\.0\.1:\d+/)", line)
            if found:
                self.url = found.group(1)
                return
        self.process.kill()
        raise AssertionError("server did not start: " + "".join(self.log) + self.process.stderr.read())

    def stop(self) -> tuple[int, str]:
        """SIGTERM, as a service manager stops it; the exit code and everything it logged."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        try:
            _, err = self.process.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.process.kill()
            _, err = self.process.communicate()
        return self.process.returncode, "".join(self.log) + err


def get(
    url: str, path: str, headers: dict[str, str] | None = None, method: str = "GET"
) -> tuple[int, bytes, dict[str, str]]:
    """One raw request: `path` goes on the request line exactly as given (no client cleanup)."""
    parts = urlsplit(url)
    connection = http.client.HTTPConnection(parts.hostname, parts.port, timeout=20)
    try:
        connection.putrequest(
            method, path, skip_host=bool(headers and "Host" in headers), skip_accept_encoding=True
        )
        for key, value in (headers or {}).items():
            connection.putheader(key, value)
        connection.endheaders()
        response = connection.getresponse()
        return response.status, response.read(), dict(response.getheaders())
    finally:
        connection.close()
