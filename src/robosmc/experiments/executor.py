"""The one executor of robosmc's runs: a sweep's points, a reproduction's run specifications, the certificate
study's parts.

:func:`dispatch` calls ``work(item)`` for every item, in this process in
order, on a local process pool, or on a Dask cluster, and hands each result
to ``done(item, result)`` in this process as soon as it finished, so what a
caller writes per finished item is written while the others still run (a
killed run loses only the items in flight). In this process nothing is
pickled (a run specification may hold closures); on a pool or a cluster
``work`` and the items must pickle.
"""

from __future__ import annotations

import json
import numbers
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Iterable

from ..errors import InvalidParameter


def _end_with_parent(parent: int) -> None:
    """In a pool worker: exit as soon as the process that started it is gone (e.g. killed with SIGKILL)."""
    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def dispatch(work: Callable[[Any], Any], items: Iterable, *, done: Callable[[Any, Any], None] | None = None,
             workers: int = 1, scheduler: str | None = None, ship=()) -> int:
    """``work(item)`` for each of ``items``; ``done(item, result)`` here as each finishes. Returns how many ran.

    Parameters
    ----------
    work : callable
        ``item -> result``; an exception in it propagates (after the items already done were handed to ``done``).
    items : iterable
        What to run; in this process (``workers <= 1`` and no ``scheduler``) in order, elsewhere in the order
        they finish.
    done : callable or None
        ``(item, result) -> None``, called in this process.
    workers : int
        Local worker processes (1: this process); a pool's workers exit when this process is killed.
    scheduler : str or None
        The address of a Dask scheduler (``workers`` is then ignored).
    ship : sequence of paths
        Files (``.py``, ``.zip``) every Dask worker needs on its path (``Client.upload_file``): a user's
        controller module (:func:`~robosmc.experiments.registry.shipped`).
    """
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise InvalidParameter(f"workers must be an integer >= 1, got {workers!r}")
    items = list(items)
    done = done or (lambda item, result: None)
    if scheduler is not None:
        from dask.distributed import Client, as_completed as dask_completed

        with Client(scheduler) as client:
            for path in ship:
                client.upload_file(str(path))
            futures = client.map(work, items, pure=False)
            where = {f.key: item for f, item in zip(futures, items)}
            for fut in dask_completed(futures):
                done(where[fut.key], fut.result())
    elif workers <= 1 or len(items) <= 1:
        for item in items:
            done(item, work(item))
    else:
        with ProcessPoolExecutor(max_workers=int(workers), initializer=_end_with_parent,
                                 initargs=(os.getpid(),)) as pool:
            futures = {pool.submit(work, item): item for item in items}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    return len(items)


def resumed_parts(work: Callable[[tuple], dict], tasks: list, folder, *, key: int, workers: int = 1,
                  resume: bool = True) -> dict:
    """Each task's part: read from ``folder/<name>.part.json`` where a finished one with the same settings is
    there (``resume``), else ``work(task)`` (which writes that file when it finishes), through :func:`dispatch`.

    A task is a tuple: its first ``key`` items name it (joined by ``-``: the file's name) and the rest are its
    settings, which a part records as ``settings`` (a part made with other settings is made again). Returns the
    parts by the task's first ``key`` items.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    done, todo = {}, []
    for task in tasks:
        f = folder / f"{'-'.join(map(str, task[:key]))}.part.json"
        part = json.loads(f.read_text()) if resume and f.is_file() else None
        if part is not None and part.get("settings") == list(task[key:]):
            done[task[:key]] = part
        else:
            todo.append(task)
    dispatch(work, todo, done=lambda task, part: done.__setitem__(task[:key], part), workers=workers)
    return done
