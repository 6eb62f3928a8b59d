"""multipart/form-data uploads (``curl -F file=@trace.csv -F kind=process``) against the raw-body
path: the same stored trace, the same Idempotency-Key semantics (the key's digest is body sha256
+ metadata, whichever form carried them), and every bad form a 4xx problem+json naming the field
with nothing stored (rows, blobs, staging files)."""

from __future__ import annotations

import gzip
from collections.abc import Callable
from typing import Any

import pyarrow.parquet as pq
import pytest
from tests.api.test_upload import CSV, PARAMS, _nan, csv_bytes, parquet_bytes, stored

from spindlewatch.api.testing import TEST_MACHINE, RunningService

URL = "/api/v1/machines/{}/traces"
PARQUET = "application/vnd.apache.parquet"
START = "2027-01-15T08:00:00Z"
LIMIT = 2_000_000  # max_upload_bytes of the svc fixture (tests/api/conftest.py)


@pytest.fixture(scope="module")
def machine_id(svc: RunningService) -> int:
    r = svc.client.post("/api/v1/machines", json={"name": "form-m", "description": TEST_MACHINE})
    assert r.status_code == 201, r.text
    mid: int = r.json()["id"]
    return mid


def form_body(parts: list[tuple[str, str | None, str | None, bytes]],
              boundary: str = "sw-test-boundary") -> tuple[bytes, str]:
    """A multipart/form-data body from (name, filename, content type, bytes), in that order."""
    out = b""
    for name, filename, ctype, data in parts:
        disp = f'form-data; name="{name}"' + (f'; filename="{filename}"' if filename else "")
        out += f"--{boundary}\r\nContent-Disposition: {disp}\r\n".encode()
        if ctype:
            out += f"Content-Type: {ctype}\r\n".encode()
        out += b"\r\n" + data + b"\r\n"
    out += f"--{boundary}--\r\n".encode()
    return out, f"multipart/form-data; boundary={boundary}"


def fields(**kw: str) -> list[tuple[str, str | None, str | None, bytes]]:
    return [(k, None, None, v.encode()) for k, v in kw.items()]


def post_form(svc: RunningService, mid: int, parts: list[tuple[str, str | None, str | None,
                                                               bytes]],
              params: dict[str, str] | None = None, headers: dict[str, str] | None = None
              ) -> Any:
    body, ctype = form_body(parts)
    return svc.client.post(URL.format(mid), content=body, params=params or {},
                           headers={"content-type": ctype, **(headers or {})})


def stored_trace(svc: RunningService, trace_id: int) -> tuple[dict[str, Any], dict[str, Any]]:
    from spindlewatch.store.models import TraceRow

    with svc.state.db.session() as s:
        t = s.get_one(TraceRow, trace_id)
        row = {k: getattr(t, k) for k in ("kind", "sha256", "n_samples", "fs_hz", "t_start",
                                          "duration_s", "tool_length_mm", "torque_signal",
                                          "position_side", "model_version")}
        table = pq.read_table(svc.state.blobs.local_path(t.blob_key))
    return row, {c: table.column(c).to_numpy() for c in table.column_names}


FORMATS: dict[str, tuple[Callable[[], bytes], str, str]] = {
    "csv": (csv_bytes, CSV, "trace.csv"),
    "gzip": (lambda: gzip.compress(csv_bytes()), "application/gzip", "trace.csv.gz"),
    "parquet": (parquet_bytes, PARQUET, "trace.parquet"),
}


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_form_and_raw_store_the_same_trace(svc: RunningService, machine_id: int,
                                           fmt: str) -> None:
    make, ctype, name = FORMATS[fmt]
    data = make()
    before = stored(svc, machine_id)
    raw = svc.client.post(URL.format(machine_id), content=data,
                          params={**PARAMS, "start_time": START}, headers={"content-type": ctype})
    assert raw.status_code == 202, raw.text[:400]
    # httpx's own multipart encoder (fields first), metadata split between form and query;
    # the file part as octet-stream: the format comes from its name
    form = svc.client.post(URL.format(machine_id), params={"torque_signal": "actual"},
                           data={"kind": "identification", "position_side": "load",
                                 "start_time": START},
                           files={"file": (name, data, "application/octet-stream")})
    assert form.status_code == 202, form.text[:400]
    assert form.headers["location"] == f"/api/v1/jobs/{form.json()['job_id']}"
    assert form.json()["trace_id"] != raw.json()["trace_id"]
    assert stored(svc, machine_id) == (before[0] + 2, before[1] + 2, before[2] + 2)
    row_raw, cols_raw = stored_trace(svc, raw.json()["trace_id"])
    row_form, cols_form = stored_trace(svc, form.json()["trace_id"])
    assert row_form == row_raw and row_raw["n_samples"] == 1000
    assert cols_form.keys() == cols_raw.keys()
    for c, v in cols_raw.items():  # bit-identical samples
        assert (cols_form[c] == v).all(), c


def test_idempotency_key_is_shared_by_both_forms(svc: RunningService, machine_id: int) -> None:
    data = csv_bytes()
    h = {"Idempotency-Key": "form-k-1"}
    r1 = svc.client.post(URL.format(machine_id), content=data, params=PARAMS,
                         headers={"content-type": CSV, **h})
    assert r1.status_code == 202, r1.text
    before = stored(svc, machine_id)
    # the same file and metadata as a form (file part FIRST, then the fields): a replay
    r2 = post_form(svc, machine_id, [("file", "t.csv", CSV, data),
                                     *fields(kind="identification", torque_signal="actual",
                                             position_side="load")], headers=h)
    assert r2.status_code == 200, r2.text[:400]
    assert (r2.json()["trace_id"], r2.json()["job_id"]) == (r1.json()["trace_id"],
                                                           r1.json()["job_id"])
    # the same key with another file, or other metadata: 422 on the key
    for parts in ([("file", "t.csv", CSV, csv_bytes(3.0)),
                   *fields(kind="identification", torque_signal="actual",
                           position_side="load")],
                  [("file", "t.csv", CSV, data),
                   *fields(kind="identification", torque_signal="setpoint",
                           position_side="load")]):
        r3 = post_form(svc, machine_id, parts, headers=h)
        assert r3.status_code == 422, r3.text[:400]
        assert r3.json()["errors"][0]["field"] == "header.Idempotency-Key"
    assert stored(svc, machine_id) == before


META = fields(kind="identification", torque_signal="actual", position_side="load")


def _file(data: bytes, name: str = "file", filename: str | None = "t.csv",
          ctype: str | None = CSV) -> tuple[str, str | None, str | None, bytes]:
    return (name, filename, ctype, data)


BAD: list[tuple[str, Callable[[], tuple[bytes, str]], dict[str, str], int, str]] = [
    ("missing file part", lambda: form_body(META), {}, 422, "form.file"),
    ("two files", lambda: form_body([_file(csv_bytes()), _file(csv_bytes()), *META]), {}, 422,
     "form.file"),
    ("file in another field", lambda: form_body([_file(csv_bytes(), name="trace"), *META]), {},
     422, "form.trace"),
    ("unknown field", lambda: form_body([_file(csv_bytes()), *META, *fields(speed="9")]), {},
     422, "form.speed"),
    ("field twice", lambda: form_body([_file(csv_bytes()), *META, *fields(kind="process")]),
     {}, 422, "form.kind"),
    ("missing kind", lambda: form_body([_file(csv_bytes()), *fields(
        torque_signal="actual", position_side="load")]), {}, 422, "form.kind"),
    ("bad kind value", lambda: form_body([_file(csv_bytes()), *fields(
        kind="both", torque_signal="actual", position_side="load")]), {}, 422, "form.kind"),
    ("bad tool length", lambda: form_body([_file(csv_bytes()), *META,
                                           *fields(tool_length_mm="-4")]), {}, 422,
     "form.tool_length_mm"),
    ("form and query disagree", lambda: form_body([_file(csv_bytes()), *META]),
     {"kind": "process"}, 422, "form.kind"),
    ("unknown torque unit", lambda: form_body([_file(csv_bytes()), *META,
                                               *fields(torque_unit="A")]), {}, 422,
     "form.torque_unit"),
    ("not a trace type", lambda: form_body([_file(csv_bytes(), filename="t.txt",
                                                  ctype="text/plain"), *META]), {}, 415,
     "form.file"),
    ("invalid trace inside", lambda: form_body([_file(_nan(csv_bytes())), *META]), {}, 422,
     "row[10]"),
    ("no boundary", lambda: (form_body([_file(csv_bytes()), *META])[0], "multipart/form-data"),
     {}, 400, "header.Content-Type"),
    ("truncated body", lambda: (form_body([_file(csv_bytes()), *META])[0][:-40],
                                form_body([])[1]), {}, 400, "body"),
    ("garbage body", lambda: (b"this is not multipart at all\r\n", form_body([])[1]), {}, 400,
     "body"),
    # the file part over the limit while the whole body is within limit + slack: the
    # streaming counter (not Content-Length) refuses it
    ("oversize file part", lambda: form_body([_file(csv_bytes(90.0)[: LIMIT + 10_000]), *META]),
     {}, 413, "body"),
    ("oversize body", lambda: form_body([_file(csv_bytes(120.0)), *META]), {}, 413, "body"),
]


@pytest.mark.parametrize(("name", "make", "params", "status", "where"), BAD,
                         ids=[b[0] for b in BAD])
def test_bad_form_is_4xx_problem_and_nothing_stored(svc: RunningService, machine_id: int,
                                                    name: str,
                                                    make: Callable[[], tuple[bytes, str]],
                                                    params: dict[str, str], status: int,
                                                    where: str) -> None:
    before = stored(svc, machine_id)
    body, ctype = make()
    r = svc.client.post(URL.format(machine_id), content=body, params=params,
                        headers={"content-type": ctype})
    assert r.status_code == status, (name, r.text[:500])
    assert r.headers["content-type"].startswith("application/problem+json")
    errs = r.json()["errors"]
    assert errs and all(e.get("fix") for e in errs), errs
    text = " ".join(f"{e['field']} {e['message']}" for e in errs)
    assert where in text, (name, text[:800])
    assert stored(svc, machine_id) == before


def test_raw_body_still_requires_the_metadata_in_the_query(svc: RunningService,
                                                           machine_id: int) -> None:
    before = stored(svc, machine_id)
    r = svc.client.post(URL.format(machine_id), content=csv_bytes(),
                        params={"torque_signal": "actual"}, headers={"content-type": CSV})
    assert r.status_code == 422, r.text[:300]
    got = {e["field"] for e in r.json()["errors"]}
    assert got == {"query.kind", "query.position_side"}
    assert stored(svc, machine_id) == before


def test_openapi_documents_raw_and_multipart_bodies(svc: RunningService) -> None:
    spec = svc.client.get("/openapi.json").json()
    body = spec["paths"]["/api/v1/machines/{machine_id}/traces"]["post"]["requestBody"]
    content = body["content"]
    assert {"text/csv", "application/gzip", PARQUET, "multipart/form-data"} <= content.keys()
    form = content["multipart/form-data"]["schema"]
    assert form["required"] == ["file"] and form["properties"]["file"]["format"] == "binary"
    assert form["properties"]["kind"]["enum"] == ["process", "identification", "calibration"]
