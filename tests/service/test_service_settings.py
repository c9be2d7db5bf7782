from service.settings import Settings


def test_defaults(monkeypatch):
    for k in ("NURSERY_DB_URL", "NURSERY_TOKEN", "NURSERY_HOST", "NURSERY_PORT", "RAY_ADDRESS"):
        monkeypatch.delenv(k, raising=False)
    s = Settings()
    assert s.db_url == "sqlite:///nursery.db"
    assert s.host == "127.0.0.1"
    assert s.token is None and s.ray_address is None
    assert s.ray_usage_stats is False


def test_reads_environment(monkeypatch):
    monkeypatch.setenv("NURSERY_DB_URL", "sqlite:////tmp/x.db")
    monkeypatch.setenv("NURSERY_TOKEN", "abc")
    monkeypatch.setenv("NURSERY_PORT", "9123")
    monkeypatch.setenv("NURSERY_MAX_RUNNING", "3")
    monkeypatch.setenv("NURSERY_MAX_GRID_EXPERIMENTS", "7")
    monkeypatch.setenv("RAY_ADDRESS", "10.0.0.1:6379")
    s = Settings()
    assert (s.db_url, s.token, s.port, s.max_running, s.max_grid_experiments) == (
        "sqlite:////tmp/x.db",
        "abc",
        9123,
        3,
        7,
    )
    assert s.ray_address == "10.0.0.1:6379"


def test_keyword_arguments_override():
    assert Settings(ray_address="x:1", port=1).ray_address == "x:1"
