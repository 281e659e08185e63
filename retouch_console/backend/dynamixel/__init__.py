"""The CRANE-X7 hardware backend over Dynamixel Protocol 2.0, and a bus emulator to prove it.

Driver side: :mod:`.driver` (start-up checks, current mode, the per-tick transactions, faults)
on the ``dynamixel-sdk``. Emulator side: :mod:`.emulator` (servos with control tables and fault
injection), :mod:`.physics` (coupled to a MuJoCo arm), :mod:`.pty_bus` (on a pseudo-terminal).
Shared: :mod:`.protocol` (packets, CRC), :mod:`.conversions` (units), :mod:`.settings` (robot.toml).
"""
