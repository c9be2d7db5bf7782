"""Grid files that name body files: ``bodies: [bodies/crab.yaml, spider]``.

An entry of a grid's ``bodies`` that ends in ``.yaml`` or ``.yml`` and is a file, relative
to the grid file's folder (or an absolute path), is a custom body named by the file's
stem (``crab``). Before the grid is submitted, each such body is

- uploaded under that name (``POST /api/v1/bodies``) when the service has no body of it;
- used as it is when the service already stores that very YAML under that name;
- refused (:class:`~api.client.ConflictError`, nothing submitted) when a different body,
  custom or builtin, holds the name;

and the grid names the body instead of the file. An entry with a ``/`` that ends in
``.yaml`` but is no file is an error (a body's name has no ``/``); ``crab.yaml`` with no
such file is left as it is, a name (a stored body may be called that).

A body uploaded for a grid the service then refuses stays stored: submitting the
corrected grid file again finds it (the same YAML) and uses it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from api.client import API, ConflictError, InvalidRequest

__all__ = ["BODY_FILE_SUFFIXES", "BodyFile", "body_files", "upload_body_files"]

#: The suffixes that make a ``bodies`` entry a body file.
BODY_FILE_SUFFIXES = (".yaml", ".yml")


class _Client(Protocol):
    def get(self, path: str, **params: Any) -> Any: ...

    def post(self, path: str, body: Any = None, **kwargs: Any) -> Any: ...


@dataclass(frozen=True)
class BodyFile:
    """One ``bodies`` entry that is a body file."""

    index: int  #: its place in ``bodies``
    entry: str  #: as the grid file writes it
    path: Path  #: the file
    name: str  #: the body's name: the file's stem

    def read(self) -> str:
        return self.path.read_text(encoding="utf-8")


def body_files(grid: dict[str, Any], base: str | Path) -> list[BodyFile]:
    """The entries of ``grid["bodies"]`` that are body files, relative to ``base``.

    Raises:
        FileNotFoundError: an entry is a path (it has a ``/``) ending in ``.yaml`` or
            ``.yml``, and no such file exists.
    """
    bodies = grid.get("bodies")
    if not isinstance(bodies, list):
        return []
    found = []
    for i, entry in enumerate(bodies):
        if not isinstance(entry, str) or not entry.lower().endswith(BODY_FILE_SUFFIXES):
            continue
        path = Path(base) / entry  # an absolute entry stays as it is
        if path.is_file():
            found.append(BodyFile(i, entry, path, path.stem))
        elif "/" in entry or "\\" in entry:
            raise FileNotFoundError(f"bodies[{i}]: no body file {entry} (looked for {path})")
    return found


def upload_body_files(
    client: _Client, grid: dict[str, Any], base: str | Path
) -> tuple[dict[str, Any], list[str]]:
    """The grid with each body file replaced by its name, the body stored on the
    service (see the module's rules); and one line per body file saying what was done.

    Raises:
        FileNotFoundError: a body file named by a path does not exist.
        ConflictError: a different body holds a body file's name on the service.
        InvalidRequest: the service refused a body file (its text names the file).
    """
    files = body_files(grid, base)
    if not files:
        return grid, []
    stored = {b["name"]: b for b in client.get(f"{API}/bodies")["data"]}
    bodies = list(grid["bodies"])
    notes = []
    for f in files:
        text = f.read()
        have = stored.get(f.name)
        if have is None:
            try:
                stored[f.name] = client.post(f"{API}/bodies", {"name": f.name, "yaml": text})
            except InvalidRequest as exc:
                raise InvalidRequest(f"{f.entry}: {exc}", exc.status, exc.detail) from None
            notes.append(f"body {f.name}: added from {f.entry}")
        elif have.get("yaml") != text:
            kind = "builtin" if have.get("builtin") else "stored"
            raise ConflictError(
                f"{f.entry}: the service has a different {kind} body named {f.name!r}; "
                "rename the file"
                + ("" if have.get("builtin") else
                   f" or delete the stored body first (nursery bodies delete {f.name})"),
                409, None)
        else:
            notes.append(f"body {f.name}: stored already with the YAML of {f.entry}")
        bodies[f.index] = f.name
    return {**grid, "bodies": bodies}, notes
