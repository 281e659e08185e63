"""Recordings: one HDF5 file each (ALOHA/ACT keys + full bilateral data), in a data folder.

See ``docs/recording-format.md`` for the file layout, the journal and the CSV columns.
"""

from retouch_console.backend.store.h5file import FORMAT_VERSION
from retouch_console.backend.store.info import RecordingInfo
from retouch_console.backend.store.journal import TakeWriter
from retouch_console.backend.store.paths import DATA_DIR_ENV, add_data_dir_argument, default_data_dir
from retouch_console.backend.store.recording import (
    COMMAND_SIGNALS,
    OPERATIONS,
    UNIT_SIGNALS,
    UNITS,
    CommandTrack,
    Recording,
    RecordingMeta,
    UnitTrack,
)
from retouch_console.backend.store.store import RecordingStore

__all__ = [
    "COMMAND_SIGNALS",
    "DATA_DIR_ENV",
    "FORMAT_VERSION",
    "OPERATIONS",
    "UNITS",
    "UNIT_SIGNALS",
    "CommandTrack",
    "Recording",
    "RecordingInfo",
    "RecordingMeta",
    "RecordingStore",
    "TakeWriter",
    "UnitTrack",
    "add_data_dir_argument",
    "default_data_dir",
]
