"""The Dynamixel bus emulator: emulated servos on a pseudo-terminal, moved by a simulated arm.

It proves the hardware driver (:mod:`retouch_console.backend.dynamixel`) without hardware, so it
sits above both the driver and the plants: :mod:`.bus_emulator` (servos with control tables and
fault injection, answering Protocol 2.0 packets), :mod:`.physics` (goal currents drive a MuJoCo
arm, a :class:`~retouch_console.backend.plants.sim_arm.SimArm`), :mod:`.pty_bus` (the bus on a
pseudo-terminal the driver opens as a serial port).
"""
