"""The one executor (robosmc.experiments.executor.dispatch) that runs sweeps, run specifications and the
certificate study's parts.

Its three ways of running (this process, a local pool, a Dask cluster) are checked on the same work against
the plain answers, computed here without it: every item run exactly once, each result handed to ``done`` with
its own item, in this process; in order where it promises order. Break-checked: handing ``done`` the results
in submission order instead of completion order pairs items with other items' results in the pool (the
``square`` check fails), and dropping the ``done`` call of the in-process branch fails the first test.
"""

from __future__ import annotations

import os

import pytest

from robosmc.errors import InvalidParameter
from robosmc.experiments.executor import dispatch


def square_and_pid(x: int) -> tuple[int, int]:
    # uneven work, so that a pool finishes items out of order
    total = sum(range((5 - x % 5) * 20000))
    return x * x + 0 * total, os.getpid()


def test_in_this_process_in_order_and_closures_allowed():
    seen = []
    offset = 7
    ran = dispatch(lambda x: x + offset, [3, 1, 2], done=lambda item, r: seen.append((item, r)))
    assert ran == 3
    assert seen == [(3, 10), (1, 8), (2, 9)]


def test_a_pool_runs_each_item_once_elsewhere_and_pairs_it_with_its_result():
    seen = {}

    def done(item, result):
        assert item not in seen, f"{item} handed back twice"
        seen[item] = result

    items = list(range(12))
    assert dispatch(square_and_pid, items, done=done, workers=2) == 12
    assert sorted(seen) == items
    assert all(seen[x][0] == x * x for x in items)
    assert all(pid != os.getpid() for _, pid in seen.values())  # run in the workers, not here


def test_an_error_propagates_after_the_finished_items_were_handed_back():
    seen = []

    def work(x):
        if x == 2:
            raise RuntimeError("item 2 fails")
        return x

    with pytest.raises(RuntimeError, match="item 2 fails"):
        dispatch(work, [0, 1, 2, 3], done=lambda item, r: seen.append(item))
    assert seen == [0, 1]  # what finished before the failure was written; nothing after it ran


@pytest.mark.parametrize("workers", [0, -1, 1.5, "2"])
def test_workers_must_be_a_positive_integer(workers):
    with pytest.raises(InvalidParameter, match="workers must be an integer >= 1"):
        dispatch(lambda x: x, [1], workers=workers)


def test_a_dask_cluster_pairs_each_item_with_its_result():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        seen = {}
        assert dispatch(square_and_pid, [4, 5, 6], done=seen.__setitem__, scheduler=cluster.scheduler_address) == 3
    assert {k: v[0] for k, v in seen.items()} == {4: 16, 5: 25, 6: 36}
