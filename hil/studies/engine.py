"""Where a study's runs go: Dask distributed, on this machine or on a cluster a user has.

A study is a list of items (serialisable data: a sweep's :class:`~hil.studies.sweep.Case`, a
Monte Carlo draw) and one module-level function that runs an item and returns plain data. By
default the runs go to a ``LocalCluster`` on 127.0.0.1 (one single-threaded worker process per
core: the plant and the ECU core are pure Python, so threads would only share the GIL);
``scheduler="tcp://HOST:PORT"`` (or Dask's own configuration, e.g. ``DASK_SCHEDULER_ADDRESS``)
sends them to a running scheduler instead. Nothing here schedules, queues or retries by itself:
Dask re-runs the tasks of a worker that dies.

Each run has a key derived from its item's content, so results are the same whatever worker
ran them and in whatever order, and a study that streams its results to a JSON-lines file
(``results``) skips, when run again with the same file, the runs already in it. Each result
carries the fingerprint of the code that computed it (:func:`code_fingerprint`): a file from
other code is refused, not resumed, since an item's content does not say which controller or
plant ran it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, is_dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from hil.errors import HilError, UsageError

__all__ = ["MAX_BATCH", "ClusterSpec", "Progress", "batch_size", "dask_client", "run_key",
           "run_study"]

@dataclass(frozen=True)
class ClusterSpec:
    """Where the runs go. ``scheduler``: a running Dask scheduler's address (``None``: Dask's
    configuration, else a local cluster of ``workers`` processes, default one per core)."""

    scheduler: str | None = None
    workers: int | None = None
    dashboard: bool = False  # serve Dask's dashboard on 127.0.0.1 and print its link


def _configured_scheduler() -> str | None:
    import dask

    address = dask.config.get("scheduler-address", None)  # DASK_SCHEDULER_ADDRESS included
    return str(address) if address else None


@contextmanager
def dask_client(spec: ClusterSpec, n_runs: int | None = None) -> Iterator[Any]:
    """A ``distributed.Client`` for ``spec``, closed (with its local cluster) on exit."""
    from distributed import Client, LocalCluster

    address = spec.scheduler or _configured_scheduler()
    if address:
        import dask

        try:  # Dask's own connect timeout (distributed.comm.timeouts.connect, 30 s)
            client = Client(address, timeout=dask.config.get("distributed.comm.timeouts.connect"))
        except OSError as exc:
            raise HilError(f"--scheduler {address}: cannot connect ({exc})") from None
        with client:
            _announce(client, spec)
            yield client
        return
    workers = spec.workers or os.cpu_count() or 1
    if n_runs is not None:
        workers = max(1, min(workers, n_runs))
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host="127.0.0.1",
                      # a free loopback port: its HTTP server (the dashboard when bokeh is
                      # installed) runs anyway, and 8787 may be another cluster's
                      dashboard_address="127.0.0.1:0",
                      silence_logs=logging.CRITICAL,  # a run's error reaches the caller
                      ) as cluster, Client(cluster) as client:
        _announce(client, spec)
        yield client


def _announce(client: Any, spec: ClusterSpec) -> None:
    if spec.dashboard:
        print(f"Dask dashboard: {client.dashboard_link}", file=sys.stderr)


def run_key(item: Any) -> str:
    """A run's identity from its content: the same item always has the same key."""
    data = asdict(item) if is_dataclass(item) and not isinstance(item, type) else item
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


class Progress:
    """``done/total``, runs per second and the time left, on one stderr line."""

    def __init__(self, total: int, label: str = "runs", stream: Any = None) -> None:
        self.total, self.label, self.stream = total, label, stream or sys.stderr
        self.start = time.monotonic()
        self.done = 0

    def __call__(self, done: int, fresh: int) -> None:
        """``done`` runs of ``total`` finished, ``fresh`` of them in this process's run."""
        self.done = done
        elapsed = max(time.monotonic() - self.start, 1e-9)
        rate = fresh / elapsed
        left = (self.total - done) / rate if rate > 0 else float("nan")
        eta = "-" if left != left else f"{left:.0f} s"
        self.stream.write(f"\r  {done}/{self.total} {self.label}, {rate:.1f}/s, "
                          f"{eta} left   ")
        if done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


#: the packages a run's result comes from, and the files of theirs that say how
_FINGERPRINTED = ("canlink", "dbc", "ecu", "hil", "plant")
_SOURCE_SUFFIXES = (".py", ".c", ".h", ".dbc", ".toml", ".json")
_INSTALLED = Path(__file__).resolve().parents[2]  # where those packages are


@lru_cache(maxsize=4)
def code_fingerprint(root: Path = _INSTALLED) -> str:
    """A digest of the source of the packages the results come from (the C core, the DBC
    and the scenarios included), as installed: a study resumed on other code would mix two
    controllers' results under one report (a Monte Carlo file from an older ECU read back
    P(overshoot > 20 %) = 3.6 % where the shipped one gives 0). ``root``: where the packages
    are (their installed place by default)."""
    digest = hashlib.sha256()
    for package in _FINGERPRINTED:
        for f in sorted((root / package).rglob("*")):
            if f.suffix in _SOURCE_SUFFIXES and f.is_file() and "__pycache__" not in f.parts:
                digest.update(f.relative_to(root).as_posix().encode() + b"\0")
                digest.update(f.read_bytes())
    return digest.hexdigest()[:16]


def _read_done(path: Path, fingerprint: str) -> dict[str, Any]:
    """The results already streamed to ``path`` (a torn last line, from a killed study, is
    ignored: that run is simply done again); a result from other code is refused."""
    done: dict[str, Any] = {}
    if not path.exists():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and "key" in row and "result" in row:
            if row.get("code") != fingerprint:
                raise UsageError(f"{path}: holds results of other code (fingerprint "
                                 f"{row.get('code') or 'none'}, this code {fingerprint}); "
                                 "expected a new --out, or the file this code wrote")
            done[row["key"]] = row["result"]
    return done


def run_study(fn: Callable[[Any], Any], items: Sequence[Any], cluster: ClusterSpec,
              results: str | Path | None = None,
              progress: Callable[[int, int], None] | None = None) -> list[Any]:
    """``fn(item)`` for every item, on Dask; the results in the items' order.

    With ``results`` each result is appended to that JSON-lines file as it arrives, and
    items whose key is already there are not run again."""
    keys = [run_key(item) for item in items]
    path = Path(results) if results is not None else None
    fingerprint = code_fingerprint()
    done = _read_done(path, fingerprint) if path is not None else {}
    todo = {k: item for k, item in zip(keys, items, strict=True) if k not in done}
    total = len(set(keys))
    if progress and len(todo) < total:  # resumed: say how much is there already
        progress(total - len(todo), 0)
    if todo:
        _run_on_dask(fn, todo, cluster, done, (path, fingerprint), progress, total)
    return [done[k] for k in keys]


#: the most runs one Dask task carries: ~0.6 s of 12 ms runs, so progress and a lost worker's
#: re-run stay fine-grained while Dask's own cost per task (~20 ms, `bench/bench_studies.py`)
#: is spread over many runs
MAX_BATCH = 50


def batch_size(runs: int, workers: int) -> int:
    """Runs per Dask task: one where there are few runs, so every worker gets at least 8
    tasks (load balance), at most :data:`MAX_BATCH`."""
    return max(1, min(MAX_BATCH, runs // (8 * max(workers, 1))))


def _run_batch(fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
    """One Dask task: ``fn`` over a few items, in order."""
    return [fn(item) for item in items]


def _run_on_dask(fn: Callable[[Any], Any], todo: dict[str, Any], cluster: ClusterSpec,
                 done: dict[str, Any], results: tuple[Path | None, str],
                 progress: Callable[[int, int], None] | None, total: int) -> None:
    from distributed import as_completed

    path, fingerprint = results
    sink = None
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            torn = path.exists() and path.stat().st_size > 0 and \
                not path.read_bytes().endswith(b"\n")
            sink = path.open("a", encoding="utf-8")
            if torn:  # a study killed mid-line: start on a line of our own
                sink.write("\n")
        except OSError as exc:
            raise HilError(f"--out {path.parent}: {exc.strerror}") from None
    try:
        with dask_client(cluster, len(todo)) as client:
            # no retries: a run that raises is an error to report, not to repeat; a run whose
            # worker dies is re-run by the scheduler (distributed.scheduler.allowed-failures)
            keys = list(todo)
            size = batch_size(len(keys), len(client.scheduler_info().get("workers", {})))
            batches = {f"batch-{keys[i]}-{len(keys[i:i + size])}": keys[i:i + size]
                       for i in range(0, len(keys), size)}
            futures = [client.submit(_run_batch, fn, [todo[k] for k in batch], key=name,
                                     pure=False) for name, batch in batches.items()]
            fresh = 0
            for future in as_completed(futures):
                for key, result in zip(batches[future.key], future.result(), strict=True):
                    done[key] = result
                    fresh += 1
                    if sink is not None:  # arrays as lists: a resumed study reads them so
                        sink.write(json.dumps({"key": key, "code": fingerprint,
                                               "result": _jsonable(result)}) + "\n")
                if sink is not None:
                    sink.flush()
                if progress:
                    progress(total - len(todo) + fresh, fresh)
    finally:
        if sink is not None:
            sink.close()
