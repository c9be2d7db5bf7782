"""The OpenAPI document at ``/openapi.json``, completed to describe the service as it
answers: FastAPI's document of the routes, plus

- every error an operation can answer, in the one error shape (:mod:`api.errors`): the
  route's own (404, 409, 503, declared on it) and those of the middleware (401 with a
  token set, 403 / 413 / 415 / 422 on a state-changing request, 421 for a foreign Host);
- the bearer scheme (``securitySchemes``) and ``security`` on each protected operation,
  when a token is set;
- links from a created grid or body to the operations that read it, so that a client
  (or a stateful test) can follow them.
"""

from __future__ import annotations

import copy
import threading
from typing import Any

from fastapi import FastAPI

from api.schemas import ErrorPublic
from api.security import STATE_CHANGING

ERROR_REF = {"$ref": "#/components/schemas/ErrorPublic"}
BEARER = "bearerAuth"

#: What each error the middleware answers means, whatever the operation.
GENERIC = {
    401: "Missing or wrong bearer token (`Authorization: Bearer <NURSERY_TOKEN>`).",
    403: "Sent by a page of another origin (`Origin`, `Sec-Fetch-Site: cross-site`).",
    413: "The body is over the size limit (`NURSERY_MAX_BODY_BYTES`, 1 MiB by default).",
    415: "The body is not JSON (`Content-Type: application/json`).",
    404: "Not found.",
    421: "The `Host` header names another server (`NURSERY_ALLOWED_HOSTS`).",
    422: "The request is not valid: `detail` lists each problem and where it is.",
}
_METHODS = ("get", "put", "post", "delete", "patch", "head", "options")


def _error_content() -> dict[str, Any]:
    return {"application/json": {"schema": dict(ERROR_REF)}}


def _components(doc: dict[str, Any]) -> dict[str, Any]:
    schemas = doc.setdefault("components", {}).setdefault("schemas", {})
    own = ErrorPublic.model_json_schema(ref_template="#/components/schemas/{model}")
    for name, schema in own.pop("$defs", {}).items():
        schemas[name] = schema
    schemas["ErrorPublic"] = own
    return doc["components"]


def _drop_unused(doc: dict[str, Any]) -> None:
    """FastAPI's own 422 shape, replaced by the one error shape, goes unless used."""
    schemas = doc["components"]["schemas"]
    used = repr(doc.get("paths", {}))
    if "#/components/schemas/HTTPValidationError'" not in used:
        schemas.pop("HTTPValidationError", None)
        if "#/components/schemas/ValidationError'" not in used + repr(schemas):
            schemas.pop("ValidationError", None)


def _operations(doc: dict[str, Any]):
    for path, item in doc.get("paths", {}).items():
        for method in _METHODS:
            if method in item:
                yield path, method, item[method]


def _links(doc: dict[str, Any], api_prefix: str) -> None:
    """Links from ``POST /grids`` (201: ``id``, ``experiment_ids``) and ``POST /bodies``
    (201: ``name``) to each operation that takes that id or name in its path."""
    sources = {
        f"{api_prefix}/grids": {"grid_id": "$response.body#/id",
                                "experiment_id": "$response.body#/experiment_ids/0"},
        f"{api_prefix}/bodies": {"name": "$response.body#/name"},
    }
    for source, values in sources.items():
        op = doc.get("paths", {}).get(source, {}).get("post")
        if op is None or "201" not in op.get("responses", {}):
            continue
        links: dict[str, Any] = {}
        for path, _method, target in _operations(doc):
            if path == source or not path.startswith(source.rsplit("/", 1)[0]):
                continue
            params = target.get("parameters", [])
            names = [p["name"] for p in params if p.get("in") == "path"]
            if not names:
                # a listing filtered by the new object (``/experiments?grid_id=``)
                query = [p["name"] for p in params if p.get("in") == "query"]
                if source.endswith("/grids") and "grid_id" in query:
                    links[target["operationId"]] = {
                        "operationId": target["operationId"],
                        "parameters": {"query.grid_id": values["grid_id"]},
                    }
                continue
            if not set(names) <= set(values):
                continue
            if source.endswith("/bodies") != path.startswith(f"{api_prefix}/bodies/"):
                continue
            links[target["operationId"]] = {
                "operationId": target["operationId"],
                "parameters": {n: values[n] for n in names},
            }
        if links:
            op["responses"]["201"]["links"] = links


def describe(doc: dict[str, Any], *, token: bool, open_paths: tuple[str, ...],
             api_prefix: str) -> dict[str, Any]:
    """Completes FastAPI's document ``doc`` in place (idempotent) and returns it."""
    components = _components(doc)
    if token:
        components.setdefault("securitySchemes", {})[BEARER] = {
            "type": "http",
            "scheme": "bearer",
            "description": "The service's NURSERY_TOKEN; the scheme name in any case.",
        }
    for path, method, op in _operations(doc):
        responses = op.setdefault("responses", {})
        extra: list[int] = [421]
        if any(p.get("in") == "path" for p in op.get("parameters", [])):
            extra.append(404)  # whatever the path names may not exist
        if method.upper() in STATE_CHANGING:
            extra += [403, 413, 415, 422]
        protected = token and path not in open_paths
        if protected:
            extra.append(401)
            op["security"] = [{BEARER: []}]
        for status in extra:
            responses.setdefault(str(status), {"description": GENERIC[status]})
        for status, response in responses.items():
            if status[:1] in ("4", "5"):
                if status == "422":
                    response["description"] = GENERIC[422]
                response["content"] = _error_content()
        op["responses"] = dict(sorted(responses.items()))
    _links(doc, api_prefix)
    _drop_unused(doc)
    return doc


def install_openapi(app: FastAPI, *, token: bool, open_paths: tuple[str, ...],
                    api_prefix: str) -> None:
    """Makes ``app.openapi()`` (and so ``/openapi.json`` and ``/docs``) answer the
    completed document."""
    lock = threading.Lock()

    def openapi() -> dict[str, Any]:
        with lock:
            if app.openapi_schema is None:
                doc = copy.deepcopy(FastAPI.openapi(app))
                app.openapi_schema = describe(doc, token=token, open_paths=open_paths,
                                              api_prefix=api_prefix)
            return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
