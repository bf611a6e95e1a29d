"""The mock's twist consumer (scripts/mock_pr2/consumer.py): a command acts
`delay` after it arrived, and a new one is taken only at the consumer's
rate, held between."""

import pytest

from mock_pr2.consumer import Consumer

A, B = ([1.0] * 6, "base"), ([2.0] * 6, "ee")
NONE = (None, "base")


def steps(c, commands, dt=0.001):
    return [c.take(k * dt, cmd) for k, cmd in enumerate(commands)]


def test_default_passes_every_command_at_once():
    assert steps(Consumer(), [A, B, A]) == [A, B, A]


def test_delay_shifts_by_whole_steps():
    out = steps(Consumer(delay=0.002), [A, B, B, A, A, A])
    assert out == [NONE, NONE, A, B, B, A]


def test_rate_samples_and_holds():
    # 250 Hz on 1 ms steps: a new command every 4th step.
    out = steps(Consumer(rate=250.0), [A, B, B, B, B, A, A, A, A])
    assert out == [A, A, A, A, B, B, B, B, A]


def test_bad_settings_are_refused():
    with pytest.raises(ValueError):
        Consumer(delay=-0.1)
    with pytest.raises(ValueError):
        Consumer(rate=float("nan"))
