"""Where the console listens and who may connect.

The console binds one address and port, or fails with one line: an address this machine cannot
bind and a port in use are errors (``--port 0`` asks for any free port; the URL printed is the
one bound). On loopback anyone on this machine may open the page, as with any local tool; bound
to any other address the console requires a secret token, as Jupyter does for a server that
executes things: the URL printed carries ``?token=…``; a request without it gets neither the
page nor the websocket (401 without a token, 403 with a wrong one), refused in the HTTP
handshake before viser sees it. A page opened with the token gets it as an HttpOnly cookie, so
its own later requests (the websocket upgrade) carry it without the page's script knowing it.

On every bind, loopback included, a request whose ``Host`` is not a name of the console (DNS
rebinding) or whose ``Origin`` is another site's (cross-site websocket hijacking) is refused
with 403 (:class:`OriginCheck`); ``--allow-origin`` adds origins (a reverse proxy's).
Every frame a page sends then passes the message guard (:mod:`.guard`) before viser reads it.

All three hook the websockets server viser starts: its ``process_request`` (the function that
answers plain HTTP requests and lets websocket upgrades through) and its connection handler are
wrapped while the server is constructed. If a hook did not take (a viser that starts its server
differently), the server is stopped and the console refuses to start: it fails closed, never open.
"""

from __future__ import annotations

import contextlib
import errno
import hmac
import http
import io
import ipaddress
import logging
import re
import secrets
import socket
import threading
import weakref
from collections.abc import Callable, Iterator, Sequence
from http.cookies import CookieError, SimpleCookie
from typing import TYPE_CHECKING
from urllib.parse import parse_qs, urlsplit

from retouch_console.errors import ConfigError

if TYPE_CHECKING:
    import viser

    from retouch_console.ui.guard import MessageGuard

log = logging.getLogger("retouch_console.ui.access")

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
        self.installed = True

        def refuse(status: http.HTTPStatus, text: str):
            self.refused += 1
            return _refusal(status, text)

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


def _host_and_port(authority: str) -> tuple[str, int | None] | None:
    """(host, port) of a Host header or an origin's authority (``name:80``, ``[::1]:80``), or None."""
    try:
        parts = urlsplit(f"//{authority}")
        host, port = parts.hostname, parts.port
    except ValueError:
        return None
    if not host or parts.username is not None or parts.path or parts.query or parts.fragment:
        return None
    return host.lower(), port


def check_origin(origin: str) -> str:
    """``origin`` (``http://name:port``, as a browser sends it) normalised, or a ConfigError."""
    parts = urlsplit(origin.strip())
    try:
        port = parts.port
    except ValueError:
        port = -1
    shape_ok = parts.scheme in ("http", "https") and parts.hostname and parts.path in ("", "/")
    if not shape_ok or port == -1:
        raise ConfigError(
            f"--allow-origin {origin!r}: give an origin as a browser sends it, e.g. http://lab-pc:8080"
        )
    default = 80 if parts.scheme == "http" else 443
    return f"{parts.scheme}://{parts.hostname.lower()}:{port or default}"


#: Sent with every page and file: no other site may frame the console (clickjacking: a page
#: laid over it takes the operator's clicks), and the page embeds no frames, plugins or forms.
#: A script policy is not possible: viser's page is one inline, self-unpacking script.
PAGE_HEADERS = {
    "Content-Security-Policy": "frame-ancestors 'none'; frame-src 'none'; object-src 'none'; "
    "base-uri 'none'; form-action 'none'",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}


class OriginCheck:
    """Refuses, in the HTTP handshake, a request whose ``Host`` or ``Origin`` is not the console's.

    Two attacks from a page the operator's own browser opens, which a loopback bind alone does
    not stop (Jupyter refuses both the same way):
    - cross-site websocket hijacking: a page of another site opens the console's websocket (a
      browser lets it; it sends the page's ``Origin``). Refused unless the ``Origin`` is the
      console's own (the same host and port as the request's ``Host``) or one of
      ``allow_origins``; a request without ``Origin`` (not a browser page) passes this check.
    - DNS rebinding: a site's name is made to resolve to 127.0.0.1, so its pages are "same
      origin" with the console. Refused unless ``Host`` names the console by an address (an IP
      literal cannot be rebound), by ``localhost``, by the bound name, by this machine's names
      for a wildcard bind, or by a host of ``allow_origins``.

    ``refused`` counts the refusals; the first of each kind is logged.
    """

    def __init__(self, host: str, allow_origins: Sequence[str] = ()) -> None:
        self.origins = frozenset(check_origin(origin) for origin in allow_origins)
        names = {"localhost", host.strip("[]").lower()}
        if host in ("0.0.0.0", "::", ""):
            names |= {socket.gethostname().lower(), socket.getfqdn().lower()}
        names |= {urlsplit(origin).hostname or "" for origin in self.origins}
        self.names = frozenset(name for name in names if name)
        self.refused = 0
        self._told: set[str] = set()
        self.installed = False

    def _host_allowed(self, host: str) -> bool:
        if host in self.names or host.endswith(".localhost"):
            return True
        try:
            ipaddress.ip_address(host)
        except ValueError:
            return False
        return True

    def problem(self, headers) -> str | None:
        """Why a request with these headers is refused, or None."""
        host_header = headers.get("Host")
        found = _host_and_port(host_header) if host_header else None
        if found is None:
            return "no valid Host header"
        host, port = found
        if not self._host_allowed(host):
            return f"Host {host!r} is not a name of this console (add its origin with --allow-origin)"
        origin = headers.get("Origin")
        if origin is None:
            return None
        try:
            normal = check_origin(origin)
        except ConfigError:
            return f"Origin {origin[:80]!r} is not a web page's origin"
        if normal in self.origins:
            return None
        # the console serves plain HTTP: its own pages' origin is http://Host
        if normal == check_origin(f"http://{host_header}"):
            return None
        return f"a page of {normal} may not use this console (add it with --allow-origin)"

    def wrap(self, inner: Callable | None) -> Callable:
        """A ``process_request`` that checks Host and Origin, then hands over to ``inner``."""
        self.installed = True

        def process_request(connection, request):
            problem = self.problem(request.headers)
            if problem is not None:
                self.refused += 1
                if problem not in self._told:
                    self._told.add(problem)
                    log.warning("refused a request: %s (told once)", problem)
                return _refusal(http.HTTPStatus.FORBIDDEN, f"refused: {problem}")
            response = inner(connection, request) if inner is not None else None
            if response is not None:  # a page or a file (an upgrade goes on as None)
                for name, value in PAGE_HEADERS.items():
                    response.headers[name] = value
            return response

        return process_request


def _refusal(status: http.HTTPStatus, text: str):
    """A one-line plain-text HTTP answer."""
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    body = (text + "\n").encode()
    headers = Headers({"Content-Type": "text/plain; charset=utf-8", "Content-Length": str(len(body))})
    return Response(status.value, status.phrase, headers, body)


#: The message guard of each server open_server made (ui.guard.MessageGuard).
_guards: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def guard_of(server: viser.ViserServer) -> MessageGuard:
    """The guard screening ``server``'s client messages; a ConfigError for a server that has none
    (one not made by :func:`open_server`: the console never runs unguarded)."""
    guard = _guards.get(server)
    if guard is None:
        raise ConfigError("this viser server has no message guard: make it with access.open_server")
    return guard


@contextlib.contextmanager
def _guarded_serving(
    checks: Sequence[OriginCheck | TokenGate], guard: MessageGuard, live: Callable[[], dict]
) -> Iterator[list[bool]]:
    """While this lasts, a websockets server started in this process answers plain requests and
    upgrades behind ``checks`` (in order) and hands viser connections whose frames ``guard``
    screens. Yields a list that holds True once the handler was wrapped."""
    import websockets.asyncio.server as ws_server

    from retouch_console.ui.guard import GuardedConnection

    original = ws_server.serve
    wrapped: list[bool] = []

    def serve(handler, *args, process_request=None, **kwargs):
        for check in reversed(checks):
            process_request = check.wrap(process_request)

        async def guarded(connection):
            await handler(GuardedConnection(connection, guard, live))

        wrapped.append(True)
        return original(guarded, *args, process_request=process_request, **kwargs)

    with _serve_patch_lock:
        ws_server.serve = serve
        try:
            yield wrapped
        finally:
            ws_server.serve = original


def open_server(
    host: str, port: int, token: str | None, allow_origins: Sequence[str] = ()
) -> viser.ViserServer:
    """A viser server on ``host``:``port`` (0: any free port), behind the Host and Origin check,
    the token if given, and the message guard (``guard_of``).

    Raises ConfigError when the address cannot be bound, the port is taken, an origin is not
    one, or a check could not be installed (the server is stopped then: it fails closed).
    """
    import viser

    from retouch_console.ui.guard import MessageGuard

    check_bindable(host, port)
    origin_check = OriginCheck(host, allow_origins)
    gate = TokenGate(token) if token is not None else None
    guard = MessageGuard()
    holder: list[viser.ViserServer] = []

    def live() -> dict:  # the connections viser serves, to know which client sent a frame
        return holder[0]._websock_server._live_connections if holder else {}

    checks: list[OriginCheck | TokenGate] = [origin_check] + ([gate] if gate is not None else [])
    # viser prints its own banner with a URL lacking the token (and "localhost" for 0.0.0.0):
    # the console prints the URLs to use itself.
    with contextlib.redirect_stdout(io.StringIO()), _guarded_serving(checks, guard, live) as wrapped:
        server = viser.ViserServer(host=host, port=port, verbose=False)
    holder.append(server)
    guard.bind(server)
    if port and server.get_port() != port:  # taken between the check and the bind
        stop_server(server)
        raise ConfigError(f"--port {port}: already in use on {host}; choose another, or --port 0")
    if not (wrapped and all(check.installed for check in checks)):
        stop_server(server)
        raise ConfigError(
            "cannot guard this viser version's web server; the console does not start unguarded"
        )
    _guards[server] = guard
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
