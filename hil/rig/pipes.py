"""Pipes a node inherits (``/dev/fd/N``): what it reads (calibration, key, run description),
what it writes (trace, counters, progress). Nothing of a run touches the disk."""

from __future__ import annotations

import os
import subprocess
import threading

from canlink.realtime import child_env
from hil.rig.result import RigError

__all__ = ["Sink", "latest_progress", "pipe_with", "progress_pipe", "start_node"]


def pipe_with(text: str, pipes: list[int]) -> str:
    """A pipe holding ``text`` for a child to read as a file (``/dev/fd/N``); its read end is
    kept in ``pipes`` until the child has started."""
    data = text.encode()
    if len(data) > 60_000:  # the pipe's buffer (64 KiB on Linux): one write, no reader yet
        raise RigError(f"{len(data)} bytes for a child's pipe: expected at most 60000")
    read_fd, write_fd = os.pipe()
    try:
        os.write(write_fd, data)
    finally:
        os.close(write_fd)
    pipes.append(read_fd)
    return f"/dev/fd/{read_fd}"


class Sink:
    """A pipe a child writes one output file into (its ``path``, ``/dev/fd/N``), read here
    by a thread until the child closes it: a run's trace never touches the disk. The write
    end is in ``pipes`` until the child has it."""

    def __init__(self, pipes: list[int]) -> None:
        self._read_fd, write_fd = os.pipe()
        pipes.append(write_fd)
        self.path = f"/dev/fd/{write_fd}"
        self._data = bytearray()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            while chunk := os.read(self._read_fd, 1 << 20):
                self._data += chunk
        finally:
            os.close(self._read_fd)

    def collect(self, timeout_s: float = 30.0) -> bytes:
        """What the child wrote (empty if it wrote nothing); call once every writer is
        gone (the children have exited, the write end here is closed)."""
        self._thread.join(timeout_s)
        return bytes(self._data)


def progress_pipe(pipes: list[int]) -> tuple[int, str]:
    """(read end, path of the write end) of the plant's progress pipe: the write end goes to
    the plant (kept in ``pipes`` until it has started), the read end stays here,
    non-blocking."""
    read_fd, write_fd = os.pipe()
    os.set_blocking(read_fd, False)
    pipes.append(write_fd)
    return read_fd, f"/dev/fd/{write_fd}"


def latest_progress(fd: int) -> float | None:
    """The latest simulation time the plant wrote, if it wrote one since the last call."""
    latest = None
    while True:
        try:
            chunk = os.read(fd, 4096)
        except BlockingIOError:
            return latest
        if not chunk:  # the plant closed it (it ended)
            return latest
        lines = chunk.decode(errors="replace").split()
        if lines:
            try:
                latest = float(lines[-1])
            except ValueError:
                pass


def start_node(cmd: list[str], pipes: list[int]) -> subprocess.Popen[bytes]:
    """Start a node with the pipes its command names; the parent's ends close once it has
    them (a restart gets fresh ones)."""
    wanted = [fd for fd in pipes if f"/dev/fd/{fd}" in cmd]
    try:
        return subprocess.Popen(cmd, pass_fds=wanted, env=child_env())
    finally:
        for fd in wanted:
            os.close(fd)
            pipes.remove(fd)
