"""radarflow.flows: Prefect flows wiring the catalog to the ops."""

import os


def prefect_offline_defaults() -> None:
    """Offline Prefect defaults, set before Prefect is imported (the CLI and ``make demo`` call it).

    No telemetry (an offline host otherwise logs an ERROR line per server start). Without
    ``PREFECT_API_URL`` flows use Prefect's ephemeral API server; on a loaded 2-core machine its first
    start (SQLite migrations) can take longer than Prefect's 20 s default.
    """
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("DO_NOT_TRACK", "1")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "120")
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")
    if not os.environ.get("PREFECT_API_URL"):
        os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_ENABLED", "true")
    home = os.environ.get("PREFECT_HOME")
    if home:  # Prefect creates its home without parents: PREFECT_HOME=.cache/prefect in a fresh clone failed
        os.makedirs(os.path.expanduser(home), exist_ok=True)
