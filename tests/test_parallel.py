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


@pytest.mark.parametrize("workers", [0, 2])
def test_progress_follows_the_quiet_switch(workers, capfd, monkeypatch):
    """With AVC_QUIET=1 a sweep writes nothing to stderr, even with progress=True, in this process or
    with a local cluster (its workers' output included: capfd reads the file descriptors); without it,
    progress=True shows the bar, named by ``desc``; the default shows it only on a terminal."""
    items = list(range(4))
    monkeypatch.delenv("AVC_QUIET", raising=False)
    capfd.readouterr()
    assert sweep(square, items, n_workers=workers, progress=True, desc="squares") == [0, 1, 4, 9]
    err = capfd.readouterr().err
    assert "squares:" in err and "/4 " in err
    assert sweep(square, items, n_workers=workers) == [0, 1, 4, 9]        # pytest's stderr is no terminal
    assert capfd.readouterr().err == ""
    monkeypatch.setenv("AVC_QUIET", "1")
    assert sweep(square, items, n_workers=workers, progress=True, desc="squares") == [0, 1, 4, 9]
    assert capfd.readouterr().err == ""
