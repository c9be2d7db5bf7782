"""The browser dashboard: one HTML page and its static assets, served by the API app.

``mount_dashboard(app)`` adds ``GET /`` (the page) and ``/dashboard/static/...`` (its
JavaScript, CSS and the plotly.js bundle of the installed ``plotly`` package, so the
page needs no network). The page reads everything else from ``/api/v1``.
"""

from __future__ import annotations

from api.dashboard.router import STATIC_PREFIX, dashboard_mounted, mount_dashboard, open_paths

__all__ = ["STATIC_PREFIX", "dashboard_mounted", "mount_dashboard", "open_paths"]
