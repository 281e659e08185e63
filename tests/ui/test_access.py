"""Who may connect: without the console's token neither the page nor the websocket, at the HTTP level.

A real HTTP client (urllib), a real websocket client (websockets) and a real browser (Debian's
Chromium through playwright) against a viser server behind the token gate; and the command line
bound off the loopback, which makes a token, prints it in the URL only and logs it nowhere.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from retouch_console.ui.access import COOKIE_PREFIX, console_urls, is_loopback, open_server, stop_server

ROOT = Path(__file__).resolve().parents[2]
TOKEN = "test-token-0123456789abcdef"
SUBPROTOCOL = f"viser-v{viser.__version__}"


def status_of(url: str, headers: dict | None = None) -> tuple[int, dict, bytes]:
    request = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, dict(response.headers), response.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


@pytest.fixture(scope="module")
def gated():
    server = open_server("127.0.0.1", 0, TOKEN)
    server.gui.add_button("Behind the gate")
    yield server
    stop_server(server)


def test_loopback_is_what_needs_no_token():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    assert console_urls("0.0.0.0", 8080, "abc")[-1] == "http://127.0.0.1:8080/?token=abc"


def test_the_page_is_refused_without_the_token_and_served_with_it(gated):
    base = f"http://127.0.0.1:{gated.get_port()}"
    code, _, body = status_of(base + "/")
    assert code == 401 and b"token" in body and b"<html" not in body.lower()
    assert status_of(base + "/?token=wrong-token-0000000000")[0] == 403
    assert status_of(base + "/index.html")[0] == 401
    code, headers, body = status_of(f"{base}/?token={TOKEN}")
    assert code == 200 and b"<html" in body.lower()
    cookie = headers["Set-Cookie"]
    assert cookie.startswith(f"{COOKIE_PREFIX}{gated.get_port()}={TOKEN}") and "HttpOnly" in cookie
    assert status_of(base + "/", {"Cookie": cookie.split(";")[0]})[0] == 200
    assert status_of(base + "/", {"Authorization": f"token {TOKEN}"})[0] == 200


def test_the_websocket_is_refused_without_the_token(gated):
    url = f"ws://127.0.0.1:{gated.get_port()}"
    before = len(gated.get_clients())
    for suffix, code in (("", 401), ("/?token=not-the-token-12345678", 403)):
        with pytest.raises(InvalidStatus) as info:
            connect(url + suffix, subprotocols=[SUBPROTOCOL], open_timeout=30)
        assert info.value.response.status_code == code
    assert len(gated.get_clients()) == before
    cookie = f"{COOKIE_PREFIX}{gated.get_port()}={TOKEN}"
    for kwargs in ({"additional_headers": {"Cookie": cookie}}, {}):
        target = url if kwargs else f"{url}/?token={TOKEN}"
        with connect(target, subprotocols=[SUBPROTOCOL], open_timeout=30, **kwargs) as ws:
            ws.recv(timeout=30)  # the server's first messages arrive: a real client


@pytest.mark.browser
def test_a_browser_gets_the_page_only_with_the_token(gated):
    chromium = "/usr/bin/chromium"
    if not os.path.exists(chromium):
        pytest.skip(f"{chromium} is not installed")
    from playwright.sync_api import sync_playwright

    base = f"http://127.0.0.1:{gated.get_port()}"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
        try:
            stranger = browser.new_page()
            response = stranger.goto(base + "/")
            assert response.status == 401
            assert "token" in stranger.content() and "Behind the gate" not in stranger.content()
            known = set(gated.get_clients())
            context = browser.new_context()
            page = context.new_page()
            page.set_default_timeout(240_000)
            assert page.goto(f"{base}/?token={TOKEN}").status == 200
            page.get_by_role("button", name="Behind the gate").wait_for()  # came over the websocket
            assert set(gated.get_clients()) - known
            # The same browser, without the token in the URL: its cookie carries it, page and websocket.
            again = context.new_page()
            again.set_default_timeout(240_000)
            sockets = []
            again.on("websocket", lambda ws: sockets.append(ws.url))
            assert again.goto(base + "/").status == 200
            again.get_by_role("button", name="Behind the gate").wait_for()
            assert sockets and all("token" not in url for url in sockets)
        finally:
            browser.close()


@pytest.mark.slow
def test_off_the_loopback_the_console_makes_a_token_prints_it_and_logs_it_nowhere(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("RETOUCH_CONSOLE_TOKEN", None)
    command = [sys.executable, "-m", "retouch_console.cli", "console", "--host", "0.0.0.0", "--port", "0"]
    command += ["--data-dir", str(tmp_path), "--no-demo", "--seconds", "600"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        urls = []
        deadline = time.monotonic() + 240
        while len(urls) < 2 and time.monotonic() < deadline:
            line = process.stdout.readline()
            assert line, process.stderr.read()
            if line.startswith("ReTouch console: "):
                urls.append(line.split()[-1])
        local = urls[-1]
        assert local.startswith("http://127.0.0.1:") and "/?token=" in local
        token = local.split("token=")[1]
        port = local.split(":")[2].split("/")[0]
        assert status_of(f"http://127.0.0.1:{port}/")[0] == 401
        assert status_of(local)[0] == 200
    finally:
        process.terminate()
        out, err = process.communicate(timeout=120)
    assert "listening on 0.0.0.0" in err
    assert token not in err and token not in out  # printed once in the URLs above, nowhere else
