"""The fault-injecting link: seeded, per packet, both directions."""

from __future__ import annotations

import pytest

from sitl.faults import FaultConfig, FaultyChannel


def deliver_all(channel: FaultyChannel[int], n: int, size: int = 40) -> list[int]:
    for i in range(n):
        channel.push(i, size, 0.0)
    return channel.pop_due(1e9)


def test_perfect_link_delivers_everything_in_order() -> None:
    assert FaultConfig().is_perfect
    assert deliver_all(FaultyChannel(FaultConfig()), 100) == list(range(100))


def test_same_seed_replays_the_same_faults() -> None:
    config = FaultConfig(loss=0.2, dup=0.1, reorder=0.1, latency_ms=50, seed=7)
    a = deliver_all(FaultyChannel(config, stream_id=3), 500)
    b = deliver_all(FaultyChannel(config, stream_id=3), 500)
    c = deliver_all(FaultyChannel(FaultConfig(loss=0.2, dup=0.1, reorder=0.1, seed=8), 3), 500)
    assert a == b and a != c


def test_loss_rate_is_about_the_configured_probability() -> None:
    got = deliver_all(FaultyChannel(FaultConfig(loss=0.2, seed=1)), 5000)
    assert 0.17 < 1 - len(got) / 5000 < 0.23


def test_duplication_delivers_some_packets_twice() -> None:
    got = deliver_all(FaultyChannel(FaultConfig(dup=0.1, seed=1)), 2000)
    assert 150 < len(got) - len(set(got)) < 250


def test_reordering_lets_later_packets_overtake() -> None:
    channel: FaultyChannel[int] = FaultyChannel(FaultConfig(reorder=0.2, seed=1))
    for i in range(200):
        channel.push(i, 40, i * 0.01)
    got = channel.pop_due(1e9)
    assert sorted(got) == list(range(200)) and got != list(range(200))


def test_latency_delays_delivery() -> None:
    channel: FaultyChannel[str] = FaultyChannel(FaultConfig(latency_ms=80))
    channel.push("x", 40, 1.0)
    assert channel.pop_due(1.079) == [] and channel.next_due_s() == pytest.approx(1.08)
    assert channel.pop_due(1.081) == ["x"]


def test_baud_limit_models_a_57600_radio() -> None:
    channel: FaultyChannel[int] = FaultyChannel(FaultConfig(baud=57600))
    for i in range(100):
        channel.push(i, 49, 0.0)  # MISSION_ITEM_INT: 49 bytes
    assert channel.next_due_s() == pytest.approx(49 / 5760)
    assert len(channel.pop_due(0.5)) == 58  # 5760 bytes/s
    assert len(channel.pop_due(10.0)) == 42


def test_full_radio_buffer_drops() -> None:
    channel: FaultyChannel[int] = FaultyChannel(FaultConfig(baud=57600, buffer_s=0.1))
    for i in range(100):
        channel.push(i, 49, 0.0)
    assert channel.dropped > 80


def test_bad_probability_is_refused() -> None:
    with pytest.raises(ValueError, match="loss"):
        FaultConfig(loss=1.5)
