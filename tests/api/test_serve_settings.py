"""``spindlewatch serve`` runs local Dask workers as processes on a multi-core machine unless
SPINDLEWATCH_DASK_PROCESSES decides (segment jobs as threads share the API's GIL with the
stream acknowledgements; see docs/service.md, streaming)."""

from __future__ import annotations

from pathlib import Path

from spindlewatch.api.cli import serve_settings
from spindlewatch.settings import Settings


def test_serve_defaults_to_worker_processes_on_several_cores(tmp_path: Path) -> None:
    base = Settings(data_dir=tmp_path)
    assert base.dask_processes is False  # the library / test default stays threads
    assert serve_settings(base, {}, 2).dask_processes is True
    assert serve_settings(base, {}, 1).dask_processes is False  # one core: nothing to gain
    explicit = {"SPINDLEWATCH_DASK_PROCESSES": "false"}
    assert serve_settings(base, explicit, 8).dask_processes is False  # the operator decides
    remote = Settings(data_dir=tmp_path, dask_scheduler="tcp://127.0.0.1:8786")
    assert serve_settings(remote, {}, 8) == remote  # no local cluster to configure
