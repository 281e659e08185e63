"""Run a :class:`BusEmulator` on a pseudo-terminal, so the unchanged SDK talks to it as to a U2D2.

The SDK opens the slave side's name (``PtyBus.port``, e.g. ``/dev/pts/7``) like a serial port;
the emulator serves the master side. The line is half-duplex like RS-485: while a (slow)
reply is pending, anything the host sends collides with it, and both are lost.
"""

from __future__ import annotations

import os
import select
import sys
import threading
import time
import tty

from retouch_console.backend.dynamixel.protocol import PacketParser
from retouch_console.backend.emulator.bus_emulator import BusEmulator
from retouch_console.errors import HardwareError

SWITCH_INTERVAL = 2e-4  # s: the interpreter's thread switch interval while serving in-process
MAX_CATCH_UP = 5  # control periods the real-time mode advances per idle wake-up


class PtyBus:
    """Serve ``emulator`` on a new pseudo-terminal, in a background thread (or :meth:`serve`).

    realtime: when the host sends no Goal Current for more than two control periods, advance
    the emulated arm with the wall clock (an idle host still sees the arm move and the bus
    watchdog fire); False = time moves only with the host's ticks.
    """

    def __init__(self, emulator: BusEmulator, *, realtime: bool = False) -> None:
        self.emulator = emulator
        self.realtime = realtime
        try:
            self.master, self.slave = os.openpty()
        except OSError as exc:
            raise HardwareError(
                f"cannot open a pseudo-terminal for the bus emulator ({exc.strerror})"
            ) from None
        tty.setraw(self.slave)  # no echo, no line editing: bytes pass unchanged
        self.port = os.ttyname(self.slave)
        self.parser = PacketParser()
        self.bytes_in = 0
        self.bytes_out = 0
        self.bytes_handled = 0  # host bytes read and acted on (instructions carried out)
        self._stop = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ life cycle

    def start(self) -> PtyBus:
        """Serve in a background thread. The SDK busy-polls the port while it waits, holding the
        interpreter lock, so the switch interval is shortened until :meth:`stop`."""
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL)
        self._thread = threading.Thread(target=self.serve, name="dynamixel-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._stop.is_set():
            return  # stopped (or unplugged) already
        self._stop.set()
        os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
            sys.setswitchinterval(self._switch_interval)
        for fd in (self.master, self.slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    def unplug(self) -> None:
        """Pull the adapter out (a fault to inject): the line's far end closes, so the host's
        port fails with EIO, as a U2D2 pulled from its USB socket does. The same as :meth:`stop`."""
        self.stop()

    def __enter__(self) -> PtyBus:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def wait_handled(self, sent: int, timeout: float = 5.0) -> bool:
        """Wait until the host's first ``sent`` bytes were acted on (writes have no reply)."""
        deadline = time.monotonic() + timeout
        while self.bytes_handled < sent:
            if time.monotonic() > deadline:
                return False
            time.sleep(1e-4)
        return True

    # ------------------------------------------------------------------ serving

    def serve(self) -> None:
        """Answer instructions until :meth:`stop` (runs in the calling thread)."""
        period = self.emulator.bus.period
        last_tick = time.monotonic()
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master, self._wake_r], [], [], period)
            if self._stop.is_set():
                return
            now = time.monotonic()
            if self.master not in ready:
                if self.realtime and now - last_tick > 2 * period:
                    # Catch up with the wall clock a few periods at a time, so a host coming
                    # back after a pause is answered at once.
                    steps = min(int((now - last_tick) / period), MAX_CATCH_UP)
                    self.emulator.advance(steps * period)
                    last_tick = now if steps == MAX_CATCH_UP else last_tick + steps * period
                continue
            data = self._read()
            for packet in self.parser.feed(data):
                steps = self.emulator.physics.steps if self.emulator.physics is not None else 0
                reply = self.emulator.handle(packet, now)
                if self.emulator.physics is not None and self.emulator.physics.steps != steps:
                    last_tick = now
                if reply.packets:
                    self._send(b"".join(reply.packets), reply.delay)
            self.bytes_handled = self.bytes_in

    def _read(self) -> bytes:
        try:
            data = os.read(self.master, 4096)
        except OSError:
            data = b""
        self.bytes_in += len(data)
        return data

    def _send(self, data: bytes, delay: float) -> None:
        if delay > 0.0:
            # Half duplex: host bytes arriving while the reply waits collide with it.
            ready, _, _ = select.select([self.master], [], [], delay)
            if ready:
                self._read()
                self.parser.feed(b"")
                self.parser.buffer.clear()
                return
        try:
            os.write(self.master, data)
        except OSError:
            return
        self.bytes_out += len(data)
