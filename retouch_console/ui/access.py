"""Where the console listens and who may connect.

The console binds one address and port, or fails with one line: an address this machine cannot
bind and a port in use are errors (``--port 0`` asks for any free port; the URL printed is the
one bound). On loopback anyone on this machine may open the page, as with any local tool; bound
to any other address the console requires a secret token, as Jupyter does for a server that
executes things: the URL printed carries ``?token=…``; a request without it gets neither the
page nor the websocket (401 without a token, 403 with a wrong one), refused in the HTTP
handshake before viser sees it. A page opened with the token gets it as an HttpOnly cookie, so
its own later requests (the websocket upgrade) carry it without the page's script knowing it.

The gate hooks the websockets server viser starts: its ``process_request`` (the function that
answers plain HTTP requests and lets websocket upgrades through) is wrapped while the server is
constructed. If the hook did not take (a viser that starts its server differently), the server
is stopped and the console refuses to start: it fails closed, never open.
"""

from __future__ import annotations

import contextlib
import errno
import hmac
import http
import io
import ipaddress
import re
import secrets
import socket
import threading
from collections.abc import Callable, Iterator
from http.cookies import CookieError, SimpleCookie
from typing import TYPE_CHECKING
from urllib.parse import parse_qs, urlsplit

from retouch_console.errors import ConfigError

if TYPE_CHECKING:
    import viser

LOCAL_HOSTS = ("localhost",)
#: A token travels in a URL unencoded: URL-safe characters only, and long enough to not be guessed.
TOKEN_PATTERN = re.compile(r"[A-Za-z0-9_~.-]{16,256}")
COOKIE_PREFIX = "retouch-console-token-"

_serve_patch_lock = threading.Lock()


def is_loopback(host: str) -> bool:
    """True when ``host`` only reaches this machine (127.0.0.0/8, ::1, localhost)."""
    if host in LOCAL_HOSTS:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_token(token: str) -> str:
    """``token`` if it can be a console's token, else a ConfigError naming what is wrong."""
    if not TOKEN_PATTERN.fullmatch(token):
        raise ConfigError(
            "--token: use 16 to 256 letters, digits or '_~.-' (it travels in the URL unencoded)"
        )
    return token


def new_token() -> str:
    """A fresh random token (192 bits)."""
    return secrets.token_urlsafe(24)


def check_bindable(host: str, port: int) -> None:
    """A ConfigError unless this machine can listen on ``host``:``port`` now (port 0: any port).

    Tried with the options asyncio's server uses (SO_REUSEADDR), so a port another server
    listens on is refused and one in TIME_WAIT is not.
    """
    if not 0 <= port <= 65535:
        raise ConfigError(f"--port {port}: not a port number (1..65535, or 0 for any free port)")
    try:
        addresses = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as exc:
        raise ConfigError(f"--host {host}: not an address or name this machine knows ({exc})") from None
    for family, kind, proto, _, address in addresses:
        with socket.socket(family, kind, proto) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if family == socket.AF_INET6:
                probe.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            try:
                probe.bind(address)
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    raise ConfigError(
                        f"--port {port}: already in use on {host} (another console?); choose another"
                        " port, or --port 0 for any free one"
                    ) from None
                if exc.errno in (errno.EACCES, errno.EPERM):
                    raise ConfigError(
                        f"--port {port}: not allowed to listen on it ({exc.strerror})"
                    ) from None
                raise ConfigError(f"--host {host}: cannot listen on this address ({exc.strerror})") from None


class TokenGate:
    """Refuses, in the HTTP handshake, every request that does not carry ``token``.

    The token is accepted from the query (``?token=…``, the printed URL), the console's cookie
    or an ``Authorization: token …`` header. ``refused`` counts the refusals (for tests and the log).
    """

    def __init__(self, token: str) -> None:
        self._token = check_token(token).encode()
        self.refused = 0
        self.installed = False

    def _presented(self, request, cookie_name: str) -> tuple[str | None, bool]:
        """(the token the request presents or None, True when it came in the query)."""
        query = parse_qs(urlsplit(request.path).query).get("token")
        if query:
            return query[0], True
        header = request.headers.get("Authorization", "")
        if header.lower().startswith("token "):
            return header[6:].strip(), False
        try:
            cookies = SimpleCookie(request.headers.get("Cookie", ""))
        except CookieError:
            return None, False
        morsel = cookies.get(cookie_name)
        return (morsel.value if morsel is not None else None), False

    def wrap(self, inner: Callable | None) -> Callable:
        """A ``process_request`` that checks the token, then hands over to ``inner`` (viser's)."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        self.installed = True

        def refuse(status: http.HTTPStatus, text: str):
            self.refused += 1
            body = (text + "\n").encode()
            headers = Headers({"Content-Type": "text/plain; charset=utf-8", "Content-Length": str(len(body))})
            return Response(status.value, status.phrase, headers, body)

        def process_request(connection, request):
            cookie_name = f"{COOKIE_PREFIX}{connection.local_address[1]}"
            presented, in_query = self._presented(request, cookie_name)
            if presented is None:
                return refuse(
                    http.HTTPStatus.UNAUTHORIZED,
                    "this console needs its token: open the URL it printed (…/?token=…)",
                )
            if not hmac.compare_digest(presented.encode(), self._token):
                return refuse(http.HTTPStatus.FORBIDDEN, "wrong token for this console")
            response = inner(connection, request) if inner is not None else None
            if response is not None and in_query:
                # The page's own later requests (its websocket) carry the token as a cookie.
                response.headers["Set-Cookie"] = (
                    f"{cookie_name}={self._token.decode()}; Path=/; HttpOnly; SameSite=Strict"
                )
            return response

        return process_request


@contextlib.contextmanager
def _gated_serving(gate: TokenGate) -> Iterator[None]:
    """While this lasts, a websockets server started in this process is behind ``gate``."""
    import websockets.asyncio.server as ws_server

    original = ws_server.serve

    def serve(handler, *args, process_request=None, **kwargs):
        return original(handler, *args, process_request=gate.wrap(process_request), **kwargs)

    with _serve_patch_lock:
        ws_server.serve = serve
        try:
            yield
        finally:
            ws_server.serve = original


def open_server(host: str, port: int, token: str | None) -> viser.ViserServer:
    """A viser server listening on ``host``:``port`` (0: any free port), behind ``token`` if given.

    Raises ConfigError when the address cannot be bound, the port is taken, or the token's gate
    could not be installed (the server is stopped then).
    """
    import viser

    check_bindable(host, port)
    gate = TokenGate(token) if token is not None else None
    # viser prints its own banner with a URL lacking the token (and "localhost" for 0.0.0.0):
    # the console prints the URLs to use itself.
    with contextlib.redirect_stdout(io.StringIO()):
        if gate is None:
            server = viser.ViserServer(host=host, port=port, verbose=False)
        else:
            with _gated_serving(gate):
                server = viser.ViserServer(host=host, port=port, verbose=False)
    if port and server.get_port() != port:  # taken between the check and the bind
        stop_server(server)
        raise ConfigError(f"--port {port}: already in use on {host}; choose another, or --port 0")
    if gate is not None and not gate.installed:
        stop_server(server)
        raise ConfigError("cannot require a token with this viser version; bind 127.0.0.1 instead")
    return server


def stop_server(server: viser.ViserServer) -> None:
    """Stop the server (without viser's "Server stopped" line: the console says it stops)."""
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


def console_urls(host: str, port: int, token: str | None) -> list[str]:
    """The URLs to print: the bound address (a wildcard: this machine's name, and loopback)."""
    query = f"/?token={token}" if token else ""
    if host in ("0.0.0.0", "::", ""):
        hosts = [socket.gethostname(), "127.0.0.1"]
    else:
        hosts = [f"[{host}]" if ":" in host else host]
    return [f"http://{h}:{port}{query}" for h in hosts]
