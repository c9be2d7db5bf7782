"""The CLI's client: ``api.client.Client`` whose errors become exit codes and one line.

Exit 1 when the service answers an error or cannot be reached; the line says which
(the service's own message for a 4xx, e.g. which field of a grid file is wrong).
"""

from __future__ import annotations

from typing import Any

import httpx

from api.cli.errors import CliError
from api.client import Client as _Client
from api.client import ClientSettings, NurseryError, describe_error

__all__ = ["Client", "ClientSettings", "describe_error"]


class Client(_Client):
    """The public client, with each service error re-raised as ``CliError``."""

    def __init__(self, url: str, token: str | None = None, timeout: float = 30.0) -> None:
        # the CLI says where and with which token; an empty token means none
        super().__init__(url, token or "", timeout)

    def request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        try:
            return super().request(method, path, **kwargs)
        except NurseryError as exc:
            raise CliError(str(exc)) from None
