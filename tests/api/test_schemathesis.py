"""Property-based API fuzzing from the OpenAPI schema (schemathesis strategies, bounded
examples per operation): no operation answers 5xx, and every error is problem+json."""

from __future__ import annotations

from typing import Any

import schemathesis
from hypothesis import HealthCheck, given, settings

from spindlewatch.api.testing import TEST_MACHINE, RunningService

EXAMPLES = 4


def test_no_server_errors(svc: RunningService) -> None:
    svc.client.post("/api/v1/machines", json={"name": "fuzz-m", "description": TEST_MACHINE})
    schema = schemathesis.openapi.from_asgi("/openapi.json", svc.client.app)
    auth = {"Authorization": f"Bearer {svc.admin_key}"}
    failures: list[tuple[Any, ...]] = []
    ops = 0
    for result in schema.get_all_operations():
        op = result.ok()
        ops += 1

        @given(case=op.as_strategy())
        @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                  suppress_health_check=list(HealthCheck))
        def check(case: Any) -> None:
            kw = case.as_transport_kwargs(base_url="http://testserver", headers=auth)
            r = svc.client.request(**_httpx(kw))
            if r.status_code >= 500 or (r.status_code >= 400 and not r.headers.get(
                    "content-type", "").startswith("application/problem+json")):
                failures.append((case.method, case.formatted_path, case.query,
                                 r.status_code, r.text[:300]))

        check()
    assert ops >= 20
    assert failures == []


def _httpx(kw: dict[str, Any]) -> dict[str, Any]:
    """requests-style transport kwargs -> httpx (TestClient) kwargs; a multipart case's
    ``files`` (values schemathesis may generate as numbers) and form ``data`` are passed on, so
    the multipart/form-data upload body is fuzzed too (before: sent without a body)."""
    out = {k: v for k, v in kw.items() if k in ("method", "url", "params", "headers", "json",
                                                  "cookies")}
    if kw.get("files") is not None:
        items = kw["files"].items() if isinstance(kw["files"], dict) else kw["files"]
        out["files"] = [(k, _part(v)) for k, v in items]
        if isinstance(kw.get("data"), dict):
            out["data"] = kw["data"]
    elif kw.get("data") is not None:
        if isinstance(kw["data"], dict):
            out["data"] = kw["data"]
        else:
            out["content"] = kw["data"]
    return out


def _part(v: Any) -> Any:
    """A multipart file value as httpx takes it: bytes, or (filename, bytes, ...)."""
    if isinstance(v, (bytes, bytearray)):
        return bytes(v)
    if isinstance(v, tuple):
        return tuple(_part(x) if i == 1 else x for i, x in enumerate(v))
    return str(v).encode()
