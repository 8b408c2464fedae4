"""Who may use the console: a localhost bind needs nothing; any other bind needs a token on every
request, and with no token configured every request is refused (fail closed).

The token comes from an environment variable or a file (first line, so a secret file made with
``openssl rand -hex 16 > token`` works); requests carry it as the ``X-Disco-Token`` header or a
``token`` query parameter (EventSource and <img> cannot set headers). Compared in constant time.
"""
from __future__ import annotations

import hmac
import ipaddress
import os
from pathlib import Path

TOKEN_HEADER = "X-Disco-Token"
MIN_TOKEN_CHARS = 16


class AccessError(ValueError):
    """A bad access configuration (unreadable token file, too short a token)."""


def is_loopback(host: str) -> bool:
    """True for a bind that only this machine can reach: 127.0.0.0/8, ::1, 'localhost'."""
    h = (host or "").strip().strip("[]")
    if h == "localhost":
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def load_token(env_var: str = "", token_file: str = "", environ=None) -> str:
    """The configured token ('' if none): the environment variable first, then the file."""
    environ = os.environ if environ is None else environ
    token = environ.get(env_var, "").strip() if env_var else ""
    if not token and token_file:
        try:
            token = Path(token_file).read_text().splitlines()[0].strip()
        except (OSError, IndexError) as e:
            raise AccessError(f"token_file '{token_file}' is not readable or empty: {e}") from None
    if token and len(token) < MIN_TOKEN_CHARS:
        raise AccessError(f"the console token is {len(token)} characters; use at least {MIN_TOKEN_CHARS}")
    return token


class AccessPolicy:
    """allowed(headers, query) for one server bound to `host` with `token` ('' = none)."""

    def __init__(self, host: str, token: str = ""):
        self.host = host
        self.token = token
        self.open = is_loopback(host)          # localhost: no token asked
        self.refuse_all = not self.open and not token

    def describe(self) -> str:
        if self.open:
            return f"bound to {self.host} (this machine only): no token asked"
        if self.refuse_all:
            return (f"bound to {self.host} with no token configured: every request is refused "
                    f"(set the token environment variable or token_file)")
        return f"bound to {self.host}: every request must carry the token"

    def allowed(self, header_token: str | None, query_token: str | None) -> bool:
        if self.open:
            return True
        if self.refuse_all:
            return False
        given = header_token or query_token or ""
        return hmac.compare_digest(given.encode(), self.token.encode())
