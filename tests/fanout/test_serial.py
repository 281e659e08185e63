"""The fan-out's base and serial backend: results by index, in order, errors with their type."""

import pytest

from retouch_console.backend.fanout import SerialFanout, open_fanout
from retouch_console.backend.fanout.base import Fanout
from retouch_console.errors import ConfigError, RecordingError


def square(x):
    return x * x


def refuse_three(x):
    if x == 3:
        raise RecordingError("three is refused")
    return x


class Reversed(Fanout):
    """A backend that finishes its calls last to first (as workers may)."""

    def completed(self, fn, calls, retry=True):
        for index in reversed(range(len(calls))):
            yield index, fn(*calls[index])


def test_no_flags_mean_serial():
    fanout = open_fanout()
    assert isinstance(fanout, SerialFanout)
    assert fanout.describe() == "serial (this process)"


def test_map_returns_results_in_the_calls_order_whatever_order_they_finish():
    calls = [(i,) for i in range(6)]
    finished = []
    assert Reversed().map(square, calls, lambda i, r: finished.append(i)) == [0, 1, 4, 9, 16, 25]
    assert finished == [5, 4, 3, 2, 1, 0]  # done() as each finished
    assert SerialFanout().map(square, calls) == [0, 1, 4, 9, 16, 25]


def test_in_order_streams_in_the_calls_order():
    assert list(Reversed().in_order(square, [(i,) for i in range(4)])) == [(0, 0), (1, 1), (2, 4), (3, 9)]


def test_a_calls_error_comes_out_with_its_own_type():
    with pytest.raises(RecordingError, match="three is refused"):
        SerialFanout().map(refuse_three, [(i,) for i in range(5)])


def test_put_and_warm_up_are_harmless_here():
    fanout = SerialFanout()
    value = object()
    assert fanout.put(value) is value
    fanout.warm_up(lambda: 1 / 0)  # never run: this process is the worker
    with fanout as same:
        assert same is fanout


def test_without_ray_the_flag_says_how_to_install_it(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ConfigError, match=r"--workers .*pip install 'retouch-console\[cluster\]'"):
        open_fanout(workers=2)


@pytest.mark.parametrize(
    "address, head",
    [
        ("127.0.0.1:6379", ("127.0.0.1", 6379)),
        ("head.lab", ("head.lab", 6379)),
        ("ray://head.lab", ("head.lab", 10001)),
        ("ray://10.0.0.2:10002", ("10.0.0.2", 10002)),
        ("auto", None),
    ],
)
def test_addresses_name_their_head(address, head):
    from retouch_console.backend.fanout.ray_fanout import head_of

    assert head_of(address) == head


@pytest.mark.parametrize(
    "address", ["127.0.0.1:port", "host:0", ":6379", "http://x/y:1", "h:70000", "h\x1b[2J:6379", "a b:1"]
)
def test_a_malformed_address_is_one_line(address):
    from retouch_console.backend.fanout.ray_fanout import head_of

    with pytest.raises(ConfigError, match="--ray-address"):
        head_of(address)
