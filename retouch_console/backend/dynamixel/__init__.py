"""The CRANE-X7 hardware backend over Dynamixel Protocol 2.0.

:mod:`.driver` (start-up checks, current mode, the per-tick transactions, faults) on the
``dynamixel-sdk``; :mod:`.protocol` (packets, CRC), :mod:`.conversions` (units),
:mod:`.settings` (robot.toml, the servos' registers). The bus emulator that proves it needs a
simulated arm, so it is a room above the plants: :mod:`retouch_console.backend.emulator`.
"""
