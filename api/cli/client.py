"""The CLI's client: ``api.client.Client`` as the commands make it.

Its errors stay the client's typed ones (:class:`~api.client.NurseryError` and its
subclasses, so that a command can tell a 404 or a 409 from others); ``api.cli.main``
turns any of them into exit 1 and one line that says which (the service's own message
for a 4xx, e.g. which field of a grid file is wrong).
"""

from __future__ import annotations

from api.client import Client as _Client
from api.client import ClientSettings, describe_error

__all__ = ["Client", "ClientSettings", "describe_error"]


class Client(_Client):
    """The public client, told where and with which token by the command line."""

    def __init__(self, url: str, token: str | None = None, timeout: float = 30.0) -> None:
        # the CLI says where and with which token; an empty token means none
        super().__init__(url, token or "", timeout)
