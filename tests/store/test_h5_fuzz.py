"""Fuzzing: whatever bytes a recording file or a journal holds, reading raises RecordingError or
returns data, nothing else. Bounded: 1300 + 300 generated files, a few seconds."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from retouch_console.backend.store.h5file import read_h5, read_header, write_h5
from retouch_console.backend.store.recording import RecordingMeta
from retouch_console.backend.store.store import RecordingStore
from retouch_console.errors import RecordingError
from retouch_console.tools.synthetic import synthetic_recording

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
JOINTS = ("a", "b", "c")


def _valid_file_bytes() -> bytes:
    rec = synthetic_recording(12, units=("leader", "follower"), joint_names=JOINTS, meta=_meta())
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "r.h5"
        write_h5(path, rec)
        return path.read_bytes()


def _meta() -> RecordingMeta:
    return RecordingMeta(robot="test", backend="simulation", controller="bilateral", params={"kp": 1.0})


def _valid_journal_bytes() -> bytes:
    with tempfile.TemporaryDirectory() as d:
        store = RecordingStore(d, recover=False)
        take = store.begin_take(_meta(), ("leader", "follower"), JOINTS, 100.0)
        row = (1.0, 2.0, 3.0)
        for i in range(40):
            take.append(i / 100, {"leader": (row,) * 4, "follower": (row,) * 4}, (row,) * 3)
            if i % 10 == 9:
                take.flush()
        data = take.path.read_bytes()
        take.abort()
        return data


VALID = _valid_file_bytes()
JOURNAL = _valid_journal_bytes()


def _mutations(base: bytes) -> list:
    """A valid file with bytes overwritten, with a span deleted, or cut short."""
    edits = st.lists(
        st.tuples(st.integers(0, len(base) - 1), st.binary(min_size=1, max_size=16)), min_size=1, max_size=6
    )

    def overwrite(pairs):
        data = bytearray(base)
        for offset, chunk in pairs:
            data[offset : offset + len(chunk)] = chunk
        return bytes(data[: len(base)])

    cut = st.integers(0, len(base) - 1).map(lambda n: base[:n])
    splice = st.tuples(st.integers(0, len(base)), st.integers(1, 256)).map(
        lambda p: base[: p[0]] + base[p[0] + p[1] :]
    )
    return [edits.map(overwrite), cut, splice]


FILES = st.one_of(
    st.binary(max_size=600),
    st.binary(max_size=600).map(lambda b: HDF5_SIGNATURE + b),
    *_mutations(VALID),
)


@pytest.mark.slow
def test_reading_any_bytes_raises_only_recording_error():
    outcomes = {"refused": 0, "read": 0}
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.h5"

        @settings(max_examples=1300, deadline=None, database=None, suppress_health_check=list(HealthCheck))
        @given(FILES)
        def check(data: bytes) -> None:
            path.write_bytes(data)
            try:
                read_header(path)
                read_h5(path)
                outcomes["read"] += 1
            except RecordingError as exc:
                assert "\n" not in str(exc)
                outcomes["refused"] += 1

        check()
    # Some edits land in padding and leave a valid file; at least 1000 were malformed.
    assert outcomes["refused"] >= 1000


def test_recovering_any_journal_raises_nothing():
    """Recovery runs when the console starts: a damaged journal must never stop it."""
    outcomes = {"recovered": 0, "broken": 0, "empty": 0}
    with tempfile.TemporaryDirectory() as d:
        store = RecordingStore(d, recover=False)
        store.journal_dir.mkdir()

        @settings(max_examples=300, deadline=None, database=None, suppress_health_check=list(HealthCheck))
        @given(st.one_of(*_mutations(JOURNAL), st.binary(max_size=300)))
        def check(data: bytes) -> None:
            for old in [*store.journal_dir.iterdir(), *store.root.glob("*.h5")]:
                old.unlink()
            (store.journal_dir / "fuzz.take").write_bytes(data)
            store.problems.clear()
            names = store.recover()
            if names:
                rec = store.load(names[0])
                assert rec.meta.incomplete and rec.n_samples <= 40
                outcomes["recovered"] += 1
            elif store.problems:
                assert (store.journal_dir / "fuzz.take.broken").exists()  # kept, never deleted
                outcomes["broken"] += 1
            else:
                outcomes["empty"] += 1

        check()
    assert sum(outcomes.values()) >= 300
    assert outcomes["recovered"] > 0 and outcomes["broken"] > 0
