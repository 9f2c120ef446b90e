"""Running a study's chunks: in this process, on local worker processes, or on a Dask cluster.

A study is a list of :class:`Chunk` s, each a pure function of its arguments (the robot's YAML
document, curve indices, seeds): the same chunk gives the same arrays wherever it runs. Every
finished chunk is written to ``<out>/chunks/<key>.npz`` (atomically: written aside, then
renamed), so a run stopped by Ctrl-C or by a dead worker resumes from the chunks on disk; a
``study.json`` manifest there says which study they belong to, so chunks of another study are
never mixed in.

Dask is imported only when a scheduler is asked for: the core stays light.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import pickle
import shutil
import sys
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import yaml

from snake_head_planner.judge.collision import SelfCollisionModel
from snake_head_planner.model.memory import keep_freed_memory
from snake_head_planner.model.reasons import in_words
from snake_head_planner.model.robot import Robot, robot_from_dict

MANIFEST = "study.json"
CHUNK_DIR = "chunks"
SCHEDULER_TIMEOUT = 10.0  # s, to reach a Dask scheduler before giving up
LOCAL = "local"  # --scheduler local: an embedded dask LocalCluster of --workers processes
# what a Dask client can reach (distributed.comm's registered backends that this install can use)
_SCHEMES = ("tcp", "tls", "ws", "wss", "inproc")
_TLS_SCHEMES = ("tls", "wss")
# where the Dask client's TLS credentials come from (dask config, e.g. ~/.config/dask/*.yaml)
_TLS_KEYS = ("distributed.comm.tls.ca-file", "distributed.comm.tls.client.cert")


class StudyError(Exception):
    """A study that cannot run, said in one line (the command prints it and exits 1)."""


@dataclass(frozen=True)
class Chunk:
    """One unit of work: ``fn(robot_doc, *args)`` returns a dict of numpy arrays."""

    key: str  # file stem, unique in its study
    fn: Callable[..., dict]
    args: tuple
    size: int  # work items (curves, samples) for the progress bar


@lru_cache(maxsize=4)
def _robot_from_text(text: str) -> Robot:
    return robot_from_dict(yaml.safe_load(text))


def robot_of(robot_text: str) -> Robot:
    """The Robot of a robot.yaml text (cached per process: workers rebuild it once)."""
    return _robot_from_text(robot_text)


_THREAD = threading.local()


def collision_model_of(robot_text: str) -> SelfCollisionModel:
    """This thread's self-collision model of a robot.yaml text, built once per worker thread: a
    query moves the model's FCL objects, so threads (a Dask worker may run several) never share
    one."""
    models = getattr(_THREAD, "models", None)
    if models is None:
        models = _THREAD.models = {}
    if robot_text not in models:
        models.clear()
        models[robot_text] = SelfCollisionModel(robot_of(robot_text))
    return models[robot_text]


# (set, get) thread-count functions of the OpenBLAS builds numpy and scipy ship or link
_BLAS_THREAD_FUNCTIONS = (("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
                          ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
                          ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
                          ("openblas_set_num_threads", "openblas_get_num_threads"))


@lru_cache(maxsize=1)
def _blas_thread_controls() -> tuple:
    """(set, get) ctypes functions of every OpenBLAS loaded in this process (none off Linux)."""
    try:
        with open("/proc/self/maps") as maps:
            paths = sorted({line.split()[-1] for line in maps if "openblas" in line.rsplit("/", 1)[-1].lower()
                            and ".so" in line})
    except OSError:
        return ()
    found = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path, mode=getattr(os, "RTLD_NOLOAD", 0) | os.RTLD_LOCAL)
        except OSError:
            continue
        for set_name, get_name in _BLAS_THREAD_FUNCTIONS:
            if hasattr(lib, set_name) and hasattr(lib, get_name):
                setter, getter = getattr(lib, set_name), getattr(lib, get_name)
                setter.argtypes, setter.restype = [ctypes.c_int], None
                getter.argtypes, getter.restype = [], ctypes.c_int
                found.append((setter, getter))
                break
    return tuple(found)


@contextmanager
def single_threaded_blas():
    """OpenBLAS on one thread inside the block (restored after). A chunk's matrix products are
    small (3 x 3 to 2000 x 128): two BLAS threads per process cost ~60 % more CPU for no
    speed-up, and --workers N processes already use the cores. Results do not depend on it."""
    controls = _blas_thread_controls()
    before = [get() for _, get in controls]
    for set_threads, _ in controls:
        set_threads(1)
    try:
        yield
    finally:
        for (set_threads, _), n in zip(controls, before):
            set_threads(n)


def call_chunk(fn: Callable[..., dict], *args) -> dict:
    """``fn(*args)`` as every chunk runs, here, on worker processes and on Dask workers: BLAS on
    one thread (numpy, imported above, has loaded its OpenBLAS by now), malloc keeping freed
    memory (:func:`keep_freed_memory`)."""
    keep_freed_memory()
    with single_threaded_blas():
        return fn(*args)


def digest(obj) -> str:
    """Short stable hash of a JSON-able object (the study's identity)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def prepare_out_dir(out: Path, identity: dict, overwrite: bool) -> Path:
    """Make ``out`` ready for the study ``identity``: returns its chunk folder.

    Resumes when ``out`` holds the same study; refuses (StudyError) a folder holding another
    study, or other files, unless ``overwrite`` (which clears what the study writes there)."""
    out = Path(out)
    manifest = out / MANIFEST
    if out.exists() and not out.is_dir():
        raise StudyError(f"--out {out} is a file, not a folder")
    if manifest.is_file():
        try:
            held = json.loads(manifest.read_text())
        except (OSError, ValueError):
            held = None
        if held != identity:
            if not overwrite:
                what = held.get("study", "another study") if isinstance(held, dict) else "an unreadable study.json"
                raise StudyError(f"{out} holds {what} with other settings; use --overwrite or another --out")
            shutil.rmtree(out / CHUNK_DIR, ignore_errors=True)
    elif out.is_dir() and any(out.iterdir()) and not overwrite:
        raise StudyError(f"{out} is not empty and holds no study; use --overwrite or another --out")
    chunks = out / CHUNK_DIR
    chunks.mkdir(parents=True, exist_ok=True)
    manifest.write_text(json.dumps(identity, indent=1, sort_keys=True))
    return chunks


def _save(path: Path, arrays: dict) -> None:
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _load(path: Path) -> dict | None:
    try:
        with np.load(path) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError):
        return None  # a truncated file from a killed run: computed again


def load_chunks(chunks: list[Chunk], chunk_dir: Path) -> list[dict] | None:
    """Results of ``chunks`` read back from ``chunk_dir``, in order, or None when any of them is
    missing or unreadable (nothing is computed)."""
    results = []
    for chunk in chunks:
        loaded = _load(Path(chunk_dir) / f"{chunk.key}.npz")
        if loaded is None:
            return None
        results.append(loaded)
    return results


def _progress(total: int, desc: str, enabled: bool):
    from tqdm import tqdm  # lazy: only long runs need it

    return tqdm(total=total, desc=desc, unit="curve", file=sys.stderr, disable=not enabled,
                dynamic_ncols=True, smoothing=0.1)


def run_chunks(
    chunks: list[Chunk],
    robot_text: str,
    chunk_dir: Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    dashboard: str | None = None,
    desc: str = "study",
    progress: bool = True,
) -> tuple[list[dict], int]:
    """Results of every chunk, in order, and how many were read back from ``chunk_dir``.

    ``scheduler`` None runs on ``workers`` local processes (in this process for 1);
    ``"local"`` on an embedded Dask LocalCluster of ``workers`` processes; any other value is a
    Dask scheduler address (``tcp://host:8786``); ``dashboard`` (HOST:PORT) gives the local
    cluster a Dask dashboard. Each result is saved as it arrives.
    """
    results: dict[str, dict] = {}
    for chunk in chunks:
        loaded = _load(chunk_dir / f"{chunk.key}.npz")
        if loaded is not None:
            results[chunk.key] = loaded
    resumed = len(results)
    todo = [c for c in chunks if c.key not in results]
    # connect first: an unreachable scheduler is one line on stderr, no progress bar before it
    connection = _connect(scheduler, workers, dashboard) if (scheduler is not None and todo) else None
    bar = _progress(sum(c.size for c in chunks), desc, progress)
    bar.update(sum(c.size for c in chunks if c.key in results))

    def done(chunk: Chunk, arrays: dict) -> None:
        _save(chunk_dir / f"{chunk.key}.npz", arrays)
        results[chunk.key] = arrays
        bar.update(chunk.size)

    try:
        if not todo:
            pass
        elif connection is not None:
            _run_dask(todo, robot_text, connection, done)
        elif workers <= 1:
            for chunk in todo:
                done(chunk, call_chunk(chunk.fn, robot_text, *chunk.args))
        else:
            _run_pool(todo, robot_text, workers, done)
    finally:
        bar.close()
    return [results[c.key] for c in chunks], resumed


def _run_pool(todo: Iterable[Chunk], robot_text: str, workers: int, done) -> None:
    # spawn: workers start clean (no copied locks or threads), exactly like Dask's processes
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(call_chunk, c.fn, robot_text, *c.args): c for c in todo}
        try:
            for future in as_completed(futures):
                done(futures[future], future.result())
        except BrokenProcessPool:
            raise StudyError("a worker process died; run the same command again to resume "
                             "from the chunks already written") from None
        except KeyboardInterrupt:
            for f in futures:
                f.cancel()
            raise


def check_scheduler(address: str) -> str:
    """``address`` if a Dask client can use it: ``local``, or ``SCHEME://HOST:PORT`` with a scheme
    of :data:`_SCHEMES` and a port in 1..65535; a TLS scheme only with the Dask config's TLS
    credentials (without them distributed fails deep inside with a 51-line TypeError). One-line
    ValueError otherwise."""
    if address == LOCAL:
        return address
    scheme, sep, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    if not sep or scheme not in _SCHEMES:
        raise ValueError(f"{address!r} is not a Dask scheduler address: give {LOCAL!r} or SCHEME://HOST:PORT "
                         f"with SCHEME one of {', '.join(_SCHEMES)}")
    if scheme != "inproc" and not (host and port.isdigit() and 1 <= int(port) <= 65535):
        raise ValueError(f"{address!r}: expected {scheme}://HOST:PORT with a port in 1..65535")
    if scheme in _TLS_SCHEMES:
        import dask.config

        missing = [k for k in _TLS_KEYS if not dask.config.get(k, None)]
        if missing:
            raise ValueError(f"{address!r}: a TLS scheduler needs the client's TLS settings in the Dask config "
                             f"({', '.join(missing)} not set)")
    return address


def _connect(scheduler: str, workers: int, dashboard: str | None = None):
    """(client, cluster or None) for a scheduler address or ``"local"`` (a LocalCluster; its
    dashboard at ``dashboard`` HOST:PORT only when asked: Dask's default is one on port 8787 of
    every interface, and ``dashboard_address=None`` alone still serves Dask's HTTP routes there, so
    without a dashboard the scheduler's HTTP server gets no routes and a free loopback port)."""
    try:
        import dask.config
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - dask is in requirements.txt
        raise StudyError(f"--scheduler needs dask.distributed ({exc})") from None
    try:
        check_scheduler(scheduler)
        if scheduler == LOCAL:
            if dashboard is not None:
                cluster = LocalCluster(n_workers=max(workers, 1), threads_per_worker=1, processes=True,
                                       dashboard_address=dashboard)
            else:
                with dask.config.set({"distributed.scheduler.http.routes": []}):
                    cluster = LocalCluster(n_workers=max(workers, 1), threads_per_worker=1, processes=True,
                                           dashboard_address=None,
                                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
            return Client(cluster), cluster
        return Client(scheduler, timeout=SCHEDULER_TIMEOUT), None
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise StudyError(f"cannot reach the Dask scheduler {scheduler!r} within "
                         f"{SCHEDULER_TIMEOUT:.0f} s ({in_words(exc)})") from None


def _run_dask(todo: list[Chunk], robot_text: str, connection, done) -> None:
    from dask.distributed import as_completed as dask_completed

    client, cluster = connection
    try:
        futures = {}
        for c in todo:
            # the key names the chunk's whole input, so two studies never share a cached result
            ident = hashlib.sha256(pickle.dumps((c.fn.__qualname__, robot_text, c.args))).hexdigest()[:16]
            futures[client.submit(call_chunk, c.fn, robot_text, *c.args, key=f"{c.key}-{ident}", pure=True,
                                  retries=2)] = c
        for future in dask_completed(list(futures)):
            done(futures[future], future.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def concatenate(results: list[dict]) -> dict:
    """One dict of arrays from chunk results (concatenated along the first axis, in order)."""
    if not results:
        return {}
    return {k: np.concatenate([r[k] for r in results], axis=0) for k in results[0]}
