"""Export edited recordings as ALOHA/ACT episodes and read one back with h5py.

No imitation-learning loader reads a recording file unchanged, so datasets are exported. The
ALOHA/ACT export writes ``episode_0.hdf5``, ``episode_1.hdf5`` … (what ACT's loader opens): one
file per recording, all at one rate (here 50 Hz, anti-aliased from the 500 Hz recordings),
float32, the follower's angle/velocity/reaction torque as ``/observations``, the command as
``/action``. With ``layout="bilateral"`` (the Bi-ACT layout) ``qpos`` and ``action`` each hold
angle, velocity and torque, 3 × 8 columns, so a policy trained on them reads force.

The recordings: a 3 s headless take (bilateral control, the scripted "reach" hand) and two
speed-ups of it (×2, ×3). ``retouch-console export-aloha NAME ... --out DIR`` does the same
from the command line.

Run from the repository: ``python examples/06_export_aloha.py [--data-dir DIR]`` (a few seconds;
recordings and ``DIR/aloha/episode_*.hdf5`` go into DIR, by default a new temporary folder).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import h5py

from retouch_console.backend.runtime.headless import make_engine, record_take, script_for
from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.export_aloha import export_aloha
from retouch_console.robot import load_robot

#: The take's length [s], the speed-ups, the dataset's rate [Hz].
SECONDS, SPEEDS, FPS = 3.0, (2.0, 3.0), 50.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", default=None, help="the store's folder (default: a new temporary one)")
    args = parser.parse_args()
    root = Path(args.data_dir or tempfile.mkdtemp(prefix="retouch-example-"))
    store = RecordingStore(root)

    engine = make_engine(load_robot(), store, ("leader", "follower"))
    start = engine.arms["leader"].hand_pose()[0]  # the leader's hand [m], where the script starts
    take = record_take(engine, script_for("reach", start, SECONDS), SECONDS, paced=False).name
    names = [take, *(store.speed_up(take, k) for k in SPEEDS)]

    written, skipped = export_aloha(store, names, root / "aloha", fps=FPS, layout="bilateral")
    assert not skipped, skipped  # an incomplete take (a safe stop cut it short) would be named here
    for name, path in written:
        print(f"{path.name}: from '{name}'")

    path = written[-1][1]  # the ×3 one
    with h5py.File(path, "r") as f:
        def show(key, item):
            if isinstance(item, h5py.Dataset):
                print(f"  /{key}: {item.shape} {item.dtype}")

        print(f"{path.name}: sim={bool(f.attrs['sim'])}, layout {f.attrs['layout'].decode()}, "
              f"{f.attrs['rate']:g} Hz from {f.attrs['source_rate']:g} Hz, "
              f"×{f.attrs['speed_factor']:g}, parent {f.attrs['parent'].decode()}")
        f.visititems(show)
        columns = [c.decode() for c in f.attrs["state_names"]]
        length = f["action"].shape[0]
    print(f"  state columns: {columns[0]} … {columns[-1]} ({len(columns)})")
    assert length == round(FPS * SECONDS / SPEEDS[-1]), length
    print(f"exported {len(written)} episodes to {root / 'aloha'}; {path.name} has {length} samples")


if __name__ == "__main__":
    main()
