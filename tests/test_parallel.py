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


def bad_input_on_two(x):
    from avc.errors import InvalidRequestError, UnstableError
    if x == 2:
        raise InvalidRequestError("two is not allowed", key="items")
    if x == 4:
        raise UnstableError("four diverges")
    return x


def test_failure_keeps_its_category():
    """A bad-input item stays a UserError (CLI exit 2), a numerical one a NumericalError (exit 3)."""
    from avc.errors import NumericalError, UserError
    with pytest.raises(UserError, match="item 2"):
        sweep(bad_input_on_two, range(3), n_workers=0, progress=False)
    with pytest.raises(NumericalError, match=r"item 0 \(4\).*four diverges"):
        sweep(bad_input_on_two, [4], n_workers=0, progress=False)
