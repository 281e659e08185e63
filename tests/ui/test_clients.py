import pytest

from retouch_console.errors import RefusedError
from retouch_console.ui.clients import ControlArbiter


def test_first_client_holds_control_and_others_watch():
    a = ControlArbiter()
    a.connect(1)
    a.connect(2)
    assert a.holder == 1 and a.may_act(1) and not a.may_act(2)
    with pytest.raises(RefusedError, match="client 1 holds control"):
        a.check(2, "play")
    assert "watching" in a.describe(2) and "you hold control" in a.describe(1)


def test_take_control_and_hand_over_on_disconnect():
    a = ControlArbiter()
    for c in (1, 2, 3):
        a.connect(c)
    a.take(3)
    assert a.may_act(3) and not a.may_act(1)
    a.disconnect(3)
    assert a.holder == 1
    a.disconnect(1)
    a.disconnect(2)
    assert a.holder is None
    with pytest.raises(RefusedError):
        a.take(9)


def test_the_console_itself_may_always_act():
    a = ControlArbiter()
    a.connect(4)
    assert a.may_act(None)
