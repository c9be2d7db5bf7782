"""docker-compose.yml and the Dockerfile, checked for the structure a cluster needs.

Docker does not run on the test machines, so this reads the files: the three services,
one image for all, a volume under the SQLite file, the environment the service needs,
workers that can scale.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

ROOT = Path(__file__).parents[2]


def compose() -> dict:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def test_the_three_services_share_one_image_built_here() -> None:
    services = compose()["services"]
    assert set(services) == {"service", "ray-head", "ray-worker"}
    for svc in services.values():
        assert svc["build"] == "." and svc["image"] == "nursery:latest"


def test_the_service_keeps_its_sqlite_file_on_a_volume() -> None:
    doc = compose()
    svc = doc["services"]["service"]
    mounts = dict(v.split(":", 1) for v in svc["volumes"])
    assert "nursery-data" in doc["volumes"]
    db_url = svc["environment"]["NURSERY_DB_URL"]
    assert db_url.startswith("sqlite:////")
    db_path = db_url.removeprefix("sqlite:///")
    assert db_path.startswith(mounts["nursery-data"] + "/")


def test_the_service_joins_the_head_and_listens_for_the_host() -> None:
    svc = compose()["services"]["service"]
    env = svc["environment"]
    assert env["RAY_ADDRESS"] == "ray-head:6379"
    assert env["NURSERY_HOST"] == "0.0.0.0"
    assert "NURSERY_TOKEN" in env
    assert svc["command"] == "nursery serve"
    assert svc["ports"] == ["127.0.0.1:8000:8000"]
    assert svc["depends_on"]["ray-head"]["condition"] == "service_healthy"


def test_workers_join_the_head_and_can_scale() -> None:
    services = compose()["services"]
    worker = services["ray-worker"]
    assert "--address=ray-head:6379" in worker["command"]
    # `--scale ray-worker=N` needs no fixed name and no host port per worker
    assert "container_name" not in worker and "ports" not in worker
    head = services["ray-head"]
    assert "--head" in head["command"] and "--port=6379" in head["command"]


def test_the_dockerfile_installs_torch_first_then_the_project() -> None:
    text = (ROOT / "Dockerfile").read_text()
    assert text.startswith("#") and "FROM python:3.11" in text
    torch = text.index("torch==2.13.0")
    project = text.index("pip install --no-cache-dir .")
    assert torch < project
    for package in ("robots", "workers", "db", "service", "api"):
        assert re.search(rf"^COPY {package} ", text, re.M), package
    assert 'CMD ["nursery", "serve"]' in text
