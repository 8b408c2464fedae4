"""Text that is safe to put in a log line.

``log_safe(text)`` escapes every character that could break a log line or forge a new one (line
feeds, carriage returns, ANSI escape sequences, the other C0/C1 controls, Unicode line/paragraph
separators, bidi overrides and other invisible format characters) and bounds the length, saying how
many characters were cut. Use it on anything a user or a remote peer controls (instructions, object
hints, frame ids, encodings, VLM replies) before it reaches a logger.
"""
from __future__ import annotations

import unicodedata

_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
# bidi controls (also category Cf, listed for clarity): ALM, LRM, RLM, LRE..RLO, LRI..PDI
_BIDI = frozenset("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
_UNSAFE_CATEGORIES = frozenset(("Cc", "Cf", "Zl", "Zp", "Cs"))


def _escape_char(ch: str) -> str:
    if ch in _NAMED:
        return _NAMED[ch]
    o = ord(ch)
    if o < 0x20 or 0x7F <= o <= 0x9F:
        return f"\\x{o:02x}"
    if ch in _BIDI or unicodedata.category(ch) in _UNSAFE_CATEGORIES:
        return f"\\u{o:04x}" if o <= 0xFFFF else f"\\U{o:08x}"
    return ch


def log_safe(text, max_len: int = 200) -> str:
    """``text`` with control characters escaped, at most ``max_len`` characters (escapes counted)
    plus a marker ``...[N chars cut]`` naming how many input characters were left out.
    ``max_len < 0``: no bound. Non-str input is converted with ``str()``."""
    if not isinstance(text, str):
        try:
            text = str(text)
        except Exception as e:  # noqa: BLE001 - a log line must never raise
            text = f"<unprintable {type(text).__name__}: {type(e).__name__}>"
    out: list[str] = []
    n = 0
    for i, ch in enumerate(text):
        e = ch if " " <= ch < "\x7f" else _escape_char(ch)
        if max_len >= 0 and n + len(e) > max_len:
            return "".join(out) + f"...[{len(text) - i} chars cut]"
        out.append(e)
        n += len(e)
    return "".join(out)
