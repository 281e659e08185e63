"""In a real Chromium: a page of another site cannot open the console's websocket (cross-site
websocket hijacking), and a site whose name resolves to 127.0.0.1 gets no page (DNS rebinding).

The console here is its web server as the console makes it (open_server: the Host and Origin
check and the message guard) with the e-stop button the page waits for; the attacker's page is
served by a second HTTP server on another port, so its origin is another site's.
"""

from __future__ import annotations

import http.server
import logging
import threading
import time

import pytest
import viser

from retouch_console.ui.access import open_server, stop_server
from tests.ui.chromium import REBOUND  # the shared browser resolves it to 127.0.0.1

pytestmark = pytest.mark.slow

TIMEOUT_MS = 60_000

ATTACK = """<!doctype html><html><body><script>
window.result = "pending";
const socket = new WebSocket("ws://127.0.0.1:%d", ["viser-v%s"]);
socket.onopen = () => { window.result = "opened"; socket.send(new Uint8Array([0x80])); };
socket.onclose = (e) => { if (window.result === "pending") window.result = "refused " + e.code; };
</script><iframe src="http://127.0.0.1:%d/" width="800" height="600"></iframe></body></html>"""


@pytest.fixture(scope="module")
def console_server():
    server = open_server("127.0.0.1", 0, None)
    server.gui.add_button("EMERGENCY STOP")
    try:
        yield server
    finally:
        stop_server(server)


@pytest.fixture(scope="module")
def attacker(console_server):
    port = console_server.get_port()
    page = (ATTACK % (port, viser.__version__, port)).encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (the standard library's name)
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(page)))
            self.end_headers()
            self.wfile.write(page)

        def log_message(self, *args):
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()


def test_another_sites_page_can_neither_open_the_websocket_nor_frame_the_console(
    browser, console_server, attacker, caplog
):
    caplog.set_level(logging.WARNING, logger="retouch_console.ui.access")
    page = browser.new_page()
    try:
        page.goto(attacker)
        page.wait_for_function("() => window.result !== 'pending'", timeout=TIMEOUT_MS)
        assert page.evaluate("window.result").startswith("refused")

        # the console in a frame of that page (to lay it under a decoy): Chromium refuses to show it
        def framed() -> list[str]:
            return [
                f.url for f in page.frames if f is not page.main_frame and f.url not in ("", "about:blank")
            ]

        deadline = time.monotonic() + TIMEOUT_MS / 1000
        while not framed() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert framed() and framed()[0].startswith("chrome-error://"), framed()
    finally:
        page.close()
    assert any("may not use this console" in r.getMessage() for r in caplog.records)
    assert console_server.get_clients() == {}


def test_a_rebound_name_gets_no_page_and_the_real_one_does(browser, console_server):
    port = console_server.get_port()
    page = browser.new_page()
    try:
        response = page.goto(f"http://{REBOUND}:{port}/")
        assert response is not None and response.status == 403
        assert REBOUND in page.inner_text("body")
        page.goto(f"http://127.0.0.1:{port}/")  # the console's own address: its page, connected
        page.get_by_role("button", name="EMERGENCY STOP").wait_for(timeout=TIMEOUT_MS)
    finally:
        page.close()
