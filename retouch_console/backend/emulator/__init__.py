"""The Dynamixel bus emulator: emulated servos on a pseudo-terminal, moved by a simulated arm.

It proves the hardware driver (:mod:`retouch_console.backend.dynamixel`) without hardware, so
it sits above both the driver and the plants: :mod:`.control_table` (one servo's registers and
access rules), :mod:`.bus_emulator` (the servos on a bus answering Protocol 2.0 packets, with
fault injection), :mod:`.physics` (goal currents drive a MuJoCo arm, a
:class:`~retouch_console.backend.plants.sim_arm.SimArm`), :mod:`.pty_bus` (the bus on a
pseudo-terminal the driver opens as a serial port).
"""
