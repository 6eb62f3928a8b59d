"""A real service (DB built by `alembic upgrade head`, blob store, in-process Dask) per backend.

Every test module using ``svc`` runs once on SQLite and once on PostgreSQL (a fresh database
created for the module and dropped after).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from spindlewatch.api.testing import RunningService, service_on_fresh_database

BACKENDS = [pytest.param("sqlite", id="sqlite"),
            pytest.param("postgres", id="postgres", marks=pytest.mark.postgres)]


@pytest.fixture(scope="module", params=BACKENDS)
def svc(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
        ) -> Iterator[RunningService]:
    tmp: Path = tmp_path_factory.mktemp(f"svc-{request.param}")
    with service_on_fresh_database(request.param, tmp, job_backoff_s=0.05,
                                   max_upload_bytes=2_000_000) as rs:
        yield rs


@pytest.fixture(scope="module", params=BACKENDS)
def paused(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
           ) -> Iterator[RunningService]:
    """A service whose job runner is NOT started: uploads queue their jobs, so the order of
    events (e.g. a pending identification, then a dependent upload) is fixed, not a race; the
    test starts the runner itself. ``JOB_MAX_ATTEMPTS`` in the test module sets the retries
    (default 3)."""
    tmp: Path = tmp_path_factory.mktemp(f"paused-{request.param}")
    attempts = int(getattr(request.module, "JOB_MAX_ATTEMPTS", 3))
    with service_on_fresh_database(request.param, tmp, start_runner=False,
                                   job_backoff_s=0.05, job_max_attempts=attempts) as rs:
        try:
            yield rs
        finally:
            rs.state.runner.close()
