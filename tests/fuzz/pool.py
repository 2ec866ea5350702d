"""A fuzz worker process seen from the parent: send a case, get the outcome, with a
time limit; a dead worker is a ``crash`` (its stderr tail is the detail), a worker that
does not answer in time is a ``hang``; either way it is restarted for the next case."""

from __future__ import annotations

import os
import pickle
import select
import struct
import subprocess
import sys
import tempfile
import time

WORKER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "worker.py")


class Worker:
    """One worker process (``RAYON_NUM_THREADS`` threads, default 1)."""

    def __init__(self, threads: int = 1, cpu: int | None = None):
        self.threads = threads
        self.cpu = cpu
        self.proc = None
        self.err = None

    def _start(self):
        env = dict(os.environ, RAYON_NUM_THREADS=str(self.threads), PYTHONUNBUFFERED="1")
        cmd = [sys.executable, WORKER]
        if self.cpu is not None and sys.platform.startswith("linux"):
            cmd = ["taskset", "-c", str(self.cpu), *cmd]
        self._close_files()
        self.err = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the worker
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.err, env=env
        )

    def _close_files(self):
        if self.proc is not None:
            for f in (self.proc.stdin, self.proc.stdout):
                if f is not None:
                    f.close()
        if self.err is not None:
            self.err.close()
            self.err = None

    def close(self):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
        self._close_files()
        self.proc = None

    def _stderr_tail(self) -> str:
        self.err.seek(0)
        return self.err.read().decode(errors="replace")[-2000:]

    def run(self, case: dict, timeout: float) -> tuple[str, str, float]:
        """``(outcome, detail, seconds)`` of one case."""
        if self.proc is None or self.proc.poll() is not None:
            self.close()
            self._start()
        blob = pickle.dumps(case)
        t0 = time.perf_counter()
        try:
            self.proc.stdin.write(struct.pack("<Q", len(blob)) + blob)
            self.proc.stdin.flush()
            head = self._read(8, t0 + timeout)
            (size,) = struct.unpack("<Q", head)
            outcome, detail = pickle.loads(self._read(size, t0 + timeout))
        except TimeoutError:
            self.close()
            return "hang", f"no answer within {timeout} s", time.perf_counter() - t0
        except (BrokenPipeError, EOFError, struct.error):
            self.proc.wait()
            code = self.proc.returncode
            detail = f"worker died (exit code {code}): {self._stderr_tail()}"
            self.close()
            return "crash", detail, time.perf_counter() - t0
        return outcome, detail, time.perf_counter() - t0

    def _read(self, size: int, deadline: float) -> bytes:
        out = self.proc.stdout
        buf = b""
        while len(buf) < size:
            left = deadline - time.perf_counter()
            if left <= 0:
                raise TimeoutError
            ready, _, _ = select.select([out], [], [], left)
            if not ready:
                raise TimeoutError
            chunk = os.read(out.fileno(), size - len(buf))
            if not chunk:
                raise EOFError
            buf += chunk
        return buf
