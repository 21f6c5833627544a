"""Link model (seeded delay/jitter/loss) and the plant's command queue."""

from __future__ import annotations

import pytest

from bus.link import CommandQueue, LinkModel


def draws(link: LinkModel, n: int) -> list[float | None]:
    return [link.transit() for _ in range(n)]


def test_same_seed_same_sequence():
    a = draws(LinkModel(0.01, 0.005, "normal", 0.2, seed=7), 500)
    b = draws(LinkModel(0.01, 0.005, "normal", 0.2, seed=7), 500)
    c = draws(LinkModel(0.01, 0.005, "normal", 0.2, seed=8), 500)
    assert a == b and a != c


def test_fixed_delay_is_exact():
    assert set(draws(LinkModel(0.028), 100)) == {0.028}


@pytest.mark.parametrize("dist", ["uniform", "normal", "exponential"])
def test_jitter_bounds_and_mean(dist):
    xs = draws(LinkModel(0.01, 0.004, dist, 0.0, seed=1), 20000)
    assert min(xs) >= 0.0
    mean = sum(xs) / len(xs)
    expected = {"uniform": 0.012, "normal": 0.01, "exponential": 0.014}[dist]
    assert mean == pytest.approx(expected, abs=3e-4)
    if dist == "uniform":
        assert 0.01 <= min(xs) and max(xs) <= 0.014


def test_loss_rate_and_counts():
    link = LinkModel(0.0, 0.0, "uniform", 0.1, seed=3)
    xs = draws(link, 20000)
    lost = sum(x is None for x in xs)
    assert link.dropped == lost and link.sent == 20000
    assert 1700 < lost < 2300  # binomial(20000, 0.1): mean 2000, sd 42


def test_loss_does_not_shift_jitter_stream():
    a = draws(LinkModel(0.0, 0.01, "uniform", 0.0, seed=5), 300)
    b = draws(LinkModel(0.0, 0.01, "uniform", 0.5, seed=5), 300)
    assert all(y is None or y == x for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("kw, msg", [
    (dict(delay=-0.001), r"link delay = -0.001 must be a finite number >= 0"),
    (dict(jitter=float("inf")), r"link jitter = inf must be a finite number >= 0"),
    (dict(drop=1.0), r"link drop = 1.0 must be in \[0, 1\)"),
    (dict(dist="cauchy"), r"link jitter distribution 'cauchy' is not one of"),
])
def test_bad_link_parameters(kw, msg):
    with pytest.raises(ValueError, match=msg):
        LinkModel(**kw)


def test_queue_zero_order_hold_and_ordering():
    q = CommandQueue()
    q.push(0.003, 0, "a")
    q.push(0.004, 1, "b")
    assert q.pop_due(0.002) is None
    assert q.pop_due(0.003) == "a"
    assert q.pop_due(0.0035) is None
    assert q.pop_due(0.004) == "b"
    assert q.applied == 2


def test_queue_newest_wins_and_stale_is_discarded():
    q = CommandQueue()
    q.push(0.010, 5, "old")  # delayed by jitter
    q.push(0.006, 6, "new")
    q.push(0.006, 4, "older")
    assert q.pop_due(0.006) == "new"
    assert (q.superseded, q.stale) == (1, 0)  # seq 4 lost to seq 6 at the same instant
    assert q.pop_due(0.010) is None  # seq 5 arrives after seq 6 was applied: stale
    assert (q.stale, q.applied) == (1, 1)


def test_queue_float_tolerance():
    q = CommandQueue()
    q.push(0.001 * 28 + 1e-12, 0, "x")
    assert q.pop_due(0.028) == "x"
