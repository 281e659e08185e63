"""The recorded leader: answers with the recording's rows, ignores torque, ends on the last row."""

import numpy as np
import pytest

from retouch_console.backend.plants.recorded import RecordedLeader
from retouch_console.errors import RecordingError


def rows(n=5, joints=8):
    angle = np.arange(n * joints, dtype=float).reshape(n, joints)
    return angle, angle * 10, angle * 100


def test_reads_row_by_row_and_ignores_torque():
    angle, velocity, torque = rows()
    leader = RecordedLeader(angle, velocity, torque, 0.002)
    for i in range(5):
        reading = leader.read()
        assert np.array_equal(reading.angle, angle[i])
        assert np.array_equal(reading.velocity, velocity[i])
        assert np.array_equal(reading.reaction_torque, torque[i])
        leader.apply(np.full(8, 1e9))
    assert leader.finished
    assert np.array_equal(leader.read().angle, angle[-1])
    assert leader.duration == pytest.approx(0.01)
    leader.rewind()
    assert leader.index == 0 and not leader.finished


def test_rows_are_read_only_copies():
    angle, velocity, torque = rows()
    leader = RecordedLeader(angle, velocity, torque, 0.002)
    angle[0, 0] = -1.0
    assert leader.read().angle[0] == 0.0
    with pytest.raises(ValueError):
        leader.read().angle[0] = 5.0


@pytest.mark.parametrize("bad", ["shape", "nan", "empty", "period"])
def test_bad_rows_are_refused(bad):
    angle, velocity, torque = rows()
    period = 0.002
    if bad == "shape":
        velocity = velocity[:3]
    elif bad == "nan":
        torque[2, 2] = np.nan
    elif bad == "empty":
        angle, velocity, torque = angle[:0], velocity[:0], torque[:0]
    else:
        period = 0.0
    with pytest.raises(RecordingError):
        RecordedLeader(angle, velocity, torque, period)
