"""avc.parallel.sweep: order, local cluster, serial mode, failures named."""

import pytest

from avc.parallel import SweepError, sweep


def square(x):
    return x * x


def fails_on_three(x):
    if x == 3:
        raise ValueError("three")
    return x


def test_serial_and_local_cluster_agree():
    items = list(range(7))
    assert sweep(square, items, n_workers=0, progress=False) == [x * x for x in items]
    assert sweep(square, items, n_workers=2, progress=False) == [x * x for x in items]


def test_failure_names_the_item():
    with pytest.raises(SweepError, match=r"item 3 \(3\).*ValueError: three"):
        sweep(fails_on_three, range(5), n_workers=0, progress=False)
    with pytest.raises(SweepError, match="item 3"):
        sweep(fails_on_three, range(5), n_workers=2, progress=False)
