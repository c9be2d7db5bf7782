"""A small HTTP client for the CLI: the service's answers become exit codes and one line.

Exit 1 when the service answers an error or cannot be reached; the line says which
(the service's own message for a 4xx, e.g. which field of a grid file is wrong).
"""

from __future__ import annotations

from typing import Any

import httpx
from pydantic_settings import BaseSettings, SettingsConfigDict

from api.cli.errors import CliError


class ClientSettings(BaseSettings):
    """Where the CLI finds the service: ``NURSERY_URL`` and ``NURSERY_TOKEN``."""

    model_config = SettingsConfigDict(env_prefix="NURSERY_", extra="ignore")

    url: str = "http://127.0.0.1:8000"
    token: str | None = None


def describe_error(response: httpx.Response) -> str:
    """The service's error in one line: the detail text, or field: problem pairs."""
    try:
        detail = response.json().get("detail")
    except ValueError:
        detail = response.text.strip()[:200]
    if isinstance(detail, list):
        parts = []
        for item in detail:
            loc = ".".join(str(x) for x in item.get("loc", ()) if x != "body")
            parts.append(f"{loc}: {item.get('msg')}" if loc else str(item.get("msg")))
        detail = "; ".join(parts)
    return f"HTTP {response.status_code}: {detail}"


class Client:
    """GET/POST against the REST API with the bearer token, if any."""

    def __init__(self, url: str, token: str | None = None, timeout: float = 30.0) -> None:
        self.url = url.rstrip("/")
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.http = httpx.Client(base_url=self.url, headers=headers, timeout=timeout)

    def request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        try:
            response = self.http.request(method, path, **kwargs)
        except httpx.HTTPError as exc:
            raise CliError(f"cannot reach the service at {self.url}: {exc}") from None
        if response.status_code >= 400:
            raise CliError(describe_error(response))
        return response

    def get(self, path: str, **params: Any) -> Any:
        clean = {k: v for k, v in params.items() if v is not None}
        return self.request("GET", path, params=clean).json()

    def get_text(self, path: str, **params: Any) -> str:
        return self.request("GET", path, params=params).text

    def get_bytes(self, path: str) -> bytes:
        return self.request("GET", path).content

    def post(self, path: str, body: Any = None) -> Any:
        return self.request("POST", path, json=body).json()
