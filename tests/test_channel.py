"""The channel model (swingloop/bus/channel.py) against its analytic distributions and closed forms,
the uplink's delivery rules and the plant's command queue."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from swingloop.bus.channel import (
    Channel,
    CommandQueue,
    GeChain,
    Uplink,
    analytic_jitter,
    ge_chain,
    netem_line,
)
from swingloop.bus.errors import ParameterError
from swingloop.bus.messages import Frame
from swingloop.bus.scenario import LinkParams, Scenario

N_KS = 100_000


def link(**kw) -> LinkParams:
    return LinkParams(**kw)


def draws(ch: Channel, n: int, period: float = 0.001) -> list[float | None]:
    return [ch.transit(i, i * period) for i in range(n)]


def test_same_seed_same_sequence_and_seeds_differ():
    p = link(delay=0.01, jitter=0.005, jitter_dist="gamma", loss="burst", drop=0.1, burst=3)
    a, b = draws(Channel(p, 7), 2000), draws(Channel(p, 7), 2000)
    c = draws(Channel(p, 8), 2000)
    assert a == b and a != c


def test_fixed_delay_is_exact():
    assert set(draws(Channel(link(delay=0.028)), 100)) == {0.028}


def test_skipped_indices_are_drawn_so_any_subset_gives_the_same_draws():
    p = link(delay=0.01, jitter=0.004, jitter_dist="pareto", shape=3.0, loss="burst",
             drop=0.2, burst=2)
    full = draws(Channel(p, 3), 300)
    ch = Channel(p, 3)
    picked = {i: ch.transit(i, i * 0.001) for i in range(0, 300, 7)}
    assert all(picked[i] == full[i] for i in picked)
    with pytest.raises(ParameterError, match="drawn in message order"):
        ch.transit(3, 0.0)


@pytest.mark.parametrize("dist, shape", [("uniform", 2.0), ("normal", 2.0),
                                         ("exponential", 2.0), ("gamma", 2.5),
                                         ("gamma", 0.7), ("pareto", 3.0)])
def test_jitter_matches_its_analytic_distribution(dist, shape):
    """Kolmogorov-Smirnov on 100,000 draws of the random part J (the delay is large enough
    that the normal one is never clipped)."""
    p = link(delay=1.0, jitter=0.004, jitter_dist=dist, shape=shape)
    ch = Channel(p, 11)
    j = np.array([ch.transit(i, 0.0) for i in range(N_KS)]) - 1.0
    res = stats.kstest(j, analytic_jitter(p).cdf)
    assert res.pvalue > 0.01, res
    # and a wrong law is told apart: the same draws against another scale
    wrong = analytic_jitter(link(jitter=0.0044, jitter_dist=dist, shape=shape))
    assert stats.kstest(j, wrong.cdf).pvalue < 1e-6


def test_slot_is_the_pseudo_periodic_sawtooth():
    ch = Channel(link(delay=0.005, slot=0.02))
    for i in range(200):
        t = i * 0.003
        wait = math.ceil(t / 0.02 - 1e-9) * 0.02 - t
        assert ch.transit(i, t) == pytest.approx(0.005 + wait, abs=1e-12)
        assert 0 <= wait < 0.02


def _burst_stats(xs: list[float | None], batches: int = 1000
                 ) -> tuple[float, float, float, float]:
    """(loss rate, mean burst, and their standard errors by batch means: the losses are
    correlated, so the binomial error would be too small)."""
    lost = np.array([x is None for x in xs])
    start = np.r_[lost[0], lost[1:] & ~lost[:-1]]
    rate, burst = float(lost.mean()), float(lost.sum() / start.sum())
    lb = lost.reshape(batches, -1).sum(axis=1).astype(float)
    sb = start.reshape(batches, -1).sum(axis=1).astype(float)
    se_rate = float(np.std(lb / lost.size * batches, ddof=1) / math.sqrt(batches))
    # a ratio estimator: var(sum lost - R sum starts) / (n mean(starts))^2
    se_burst = float(np.std(lb - burst * sb, ddof=1) / (math.sqrt(batches) * sb.mean()))
    return rate, burst, se_rate, se_burst


@pytest.mark.parametrize("kw", [
    dict(loss="burst", drop=0.05, burst=3.0),  # the "5 % bursty loss, mean burst 3"
    dict(loss="gilbert_elliott", ge_p=0.05, ge_r=0.25, ge_loss_good=0.01, ge_loss_bad=0.7),
])
def test_gilbert_elliott_loss_rate_and_mean_burst_match_the_closed_form(kw):
    """On 10^6 messages: within 4 standard errors (batch means; about 1 % of the value)."""
    p = link(**kw)
    ch = Channel(p, 5)
    xs = draws(ch, 1_000_000)
    rate, burst, se_rate, se_burst = _burst_stats(xs)
    chain = ge_chain(p)
    assert se_rate < 0.01 * chain.loss_rate and se_burst < 0.01 * chain.mean_burst
    assert abs(rate - chain.loss_rate) < 4 * se_rate, (rate, se_rate)
    assert abs(burst - chain.mean_burst) < 4 * se_burst, (burst, se_burst)
    assert ch.lost == sum(x is None for x in xs)
    # a wrong chain is told apart: 10 % more loss is many standard errors away
    assert abs(rate - 1.1 * chain.loss_rate) > 4 * se_rate


def test_burst_form_closed_form():
    ch = ge_chain(link(loss="burst", drop=0.05, burst=3.0))
    assert ch.loss_rate == pytest.approx(0.05) and ch.mean_burst == pytest.approx(3.0)
    # Bernoulli is the chain with equal loss in both states: bursts of 1 / (1 - L)
    b = GeChain(0.3, 0.6, 0.2, 0.2)
    assert b.loss_rate == pytest.approx(0.2) and b.mean_burst == pytest.approx(1 / 0.8)


def test_bernoulli_loss_rate_and_loss_does_not_shift_the_delays():
    a = draws(Channel(link(jitter=0.01), 5), 300)
    b = draws(Channel(link(jitter=0.01, drop=0.5), 5), 300)
    assert all(y is None or y == x for x, y in zip(a, b, strict=True))
    ch = Channel(link(drop=0.1), 3)
    xs = draws(ch, 20000)
    assert ch.lost == sum(x is None for x in xs) and ch.sent == 20000
    assert 1700 < ch.lost < 2300  # binomial(20000, 0.1): mean 2000, sd 42


def test_outages_lose_everything_sent_inside_them():
    ch = Channel(link(delay=0.01, outages="0.1:0.2, 0.5:0.55"), 1)
    xs = draws(ch, 1000)
    inside = [0.1 <= i * 0.001 < 0.2 or 0.5 <= i * 0.001 < 0.55 for i in range(1000)]
    assert [x is None for x in xs] == inside and ch.outage == 150 and ch.lost == 0


def test_no_reordering_holds_a_message_behind_the_previous_one():
    p = dict(delay=0.005, jitter=0.01, jitter_dist="exponential")
    free = draws(Channel(link(**p), 2), 5000)
    ch = Channel(link(**p, reorder=False), 2)
    fifo = draws(ch, 5000)
    arrivals = [i * 0.001 + x for i, x in enumerate(fifo)]
    assert all(b >= a for a, b in zip(arrivals, arrivals[1:], strict=False))
    free_arr = [i * 0.001 + x for i, x in enumerate(free)]
    overtaken = sum(b < a for a, b in zip(free_arr, free_arr[1:], strict=False))
    assert overtaken > 100 and ch.held > 100
    assert all(f >= x for f, x in zip(fifo, free, strict=True))  # held back, never earlier


def test_trace_replay_looping_or_not(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("delay,lost\n0.010,0\n0.012,0\nlost,\n0.020,0\n0.015,1\n")
    ch = Channel(link(trace=str(path), trace_loop=True, delay=0.001))
    xs = draws(ch, 10)
    expect = [0.011, 0.013, None, 0.021, None] * 2
    assert [None if x is None else round(x, 9) for x in xs] == expect
    once = Channel(link(trace=str(path)), where="link.smes")
    draws(once, 5)
    with pytest.raises(ParameterError, match=r"link.smes.trace = .* has 5 rows .*trace_loop"):
        once.transit(5, 0.005)


def test_trace_errors_name_the_file_and_row(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("delay\n0.01\nsoon\n")
    with pytest.raises(ParameterError, match=r"row 3: delay 'soon' is not a number"):
        Channel(link(trace=str(bad)))
    with pytest.raises(ParameterError, match="cannot read it"):
        Channel(link(trace=str(tmp_path / "missing.csv")))


@pytest.mark.parametrize("kw, msg", [
    (dict(link__jitter_dist="cauchy"), r"link.jitter_dist = 'cauchy' is not one of"),
    (dict(link__loss="burst", link__drop=0.6, link__burst=1.0),
     r"\[link\] drop = 0.6 with burst = 1.0 needs P\(Good -> Bad\)"),
    (dict(uplink__jitter=0.01, uplink__jitter_dist="pareto", uplink__shape=1.0),
     r"\[uplink\] shape = 1.0: a pareto jitter needs shape > 1"),
    (dict(link__trace="x.csv", link__jitter=0.01), r"\[link\] trace = 'x.csv' gives"),
    (dict(link__outages="0.3:0.1"), r"link.outages item '0.3:0.1': need 0 <= START < END"),
    (dict(uplink__smes__drop=1.5), r"\[uplink.smes\] uplink.drop = 1.5 is out of range"),
])
def test_bad_channel_tables_name_the_key(kw, msg):
    with pytest.raises(ParameterError, match=msg):
        Scenario().replace(**kw)


def test_per_device_and_per_direction_tables():
    scn = Scenario().replace(link__delay=0.02, link__sssc__delay=0.05, uplink__smes__jitter=0.01)
    assert scn.channel("smes", "down").delay == 0.02
    assert scn.channel("sssc", "down").delay == 0.05
    assert scn.channel("smes", "up").jitter == 0.01 and scn.channel("sssc", "up").jitter == 0
    up, down = Channel.for_device(scn, "smes", "up"), Channel.for_device(scn, "smes", "down")
    assert not up.ideal and down.where == "link.smes" and up.where == "uplink.smes"


def test_netem_line():
    assert netem_line(link(delay=0.028))[0] == "delay 28ms"
    assert netem_line(link(delay=0.01, jitter=0.004))[0] == "delay 12ms 2ms"
    line, notes = netem_line(link(delay=0.01, jitter=0.002, jitter_dist="normal", loss="burst",
                                  drop=0.05, burst=3))
    assert line.startswith("delay 10ms 2ms distribution normal loss gemodel ")
    assert "33.3333% 100% 0%" in line and not notes
    assert "no gamma distribution" in netem_line(link(jitter=0.01, jitter_dist="gamma"))[1][0]


def _frame(seq: int) -> Frame:
    return Frame(seq, seq * 0.001, 0, 0, 0, 0, 0, 0, 1.0, (0.0,))


def test_uplink_delivers_in_arrival_order_and_drops_stale_frames():
    class Fixed:  # a channel with chosen transits
        ideal = False

        def __init__(self, taus):
            self.taus = taus

        def transit(self, n, t):
            return self.taus[n]

        def counters(self):
            return {}

    up = Uplink(Fixed([0.005, 0.001, None, 0.0005]))
    for k in range(4):
        up.send(_frame(k), k * 0.001)
    assert up.due(0.0019) == []
    got = up.due(0.0021)  # frame 1 (arrives 0.002) is there; frame 0 not yet
    assert [f.seq for f in got] == [1] and got[0].t_recv == pytest.approx(0.002)
    got = up.due(0.006)  # frame 3 (0.0035) delivered; frame 0 (0.005) is older: stale
    assert [f.seq for f in got] == [3] and up.stale == 1 and up.delivered == 2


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
