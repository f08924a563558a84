"""Whether a network endpoint answers: a quick TCP check, used by the recorders (to drop a
live stream nobody receives) and by the viewing layer (to warn before a run)."""

from __future__ import annotations

import socket
from urllib.parse import urlsplit

__all__ = ["reachable", "split_url"]


def split_url(url: str):
    """``urlsplit`` of a Rerun URL (``rerun+http://``, ``rerun+https://``, ``rerun://``) as the
    plain http(s) URL Rerun reads it as (ValueError from urlsplit for an unclosed IPv6 host)."""
    return urlsplit(url.replace("rerun+", "", 1).replace("rerun://", "http://", 1))


def reachable(url: str) -> bool:
    """Whether something accepts TCP connections at ``url``'s host and port (a quick check)."""
    parts = split_url(url)
    port = parts.port or (443 if parts.scheme == "https" else 9876 if url.startswith("rerun://") else 80)
    try:
        socket.create_connection((parts.hostname or "127.0.0.1", port), 1.0).close()
        return True
    except OSError:
        return False
