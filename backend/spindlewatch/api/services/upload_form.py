"""A multipart/form-data trace upload (``curl -F file=@trace.csv -F kind=process ...``), parsed
as it streams in: the file part goes chunk by chunk into the staging file (hashed, counted
against the upload limit) exactly like a raw body; the small metadata fields are kept.

The body is never held in memory nor spooled to a temporary file first (Starlette's
``request.form()`` would spool it, then we would copy it): ``python_multipart.MultipartParser``
calls back per chunk and the file bytes are written where the raw path writes them.

Rules (each a problem+json naming the field): exactly one file part, in the field ``file``
(none: 422 ``form.file``; two: 422 ``form.file``; a file in another field or an unknown field:
422 ``form.<name>``); metadata fields at most ``FIELD_MAX_BYTES`` each; the file part's format
from its Content-Type, else (none or application/octet-stream) from the file name
(.csv, .csv.gz / .gz, .parquet), else 415 ``form.file``; file larger than the limit: 413
``body`` (the whole body may exceed it by ``FORM_SLACK_BYTES`` of boundaries and fields);
a malformed or truncated multipart body: 400 ``body``.
"""

from __future__ import annotations

import hashlib
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from python_multipart.exceptions import MultipartParseError
from python_multipart.multipart import MultipartParser, parse_options_header

from spindlewatch.api.problems import Problem, field_error

FILE_FIELD = "file"
META_FIELDS = ("kind", "torque_signal", "position_side", "tool_length_mm", "torque_unit",
               "position_unit", "start_time")
FIELD_MAX_BYTES = 200
FORM_SLACK_BYTES = 64 * 1024
"""Bytes a multipart body may carry beyond the file limit: boundaries, part headers, fields."""
MAX_PARTS = 1 + len(META_FIELDS)
SUFFIX_FORMATS = ((".csv.gz", "csv.gz"), (".gz", "csv.gz"), (".csv", "csv"),
                  (".parquet", "parquet"), (".pq", "parquet"))


@dataclass
class FormUpload:
    """What a multipart body held: the file (its format, sha256 and size, written to
    ``path``) and the metadata fields as strings."""

    path: Path
    fmt: str | None = None
    sha256: str = ""
    size: int = 0
    filename: str | None = None
    fields: dict[str, str] = field(default_factory=dict)


def boundary_of(content_type: str) -> bytes:
    """The boundary parameter of a multipart/form-data Content-Type (400 problem if none)."""
    _, opts = parse_options_header(content_type)
    b = opts.get(b"boundary")
    if not b or len(b) > 200:
        raise _bad("header.Content-Type", "multipart/form-data without a boundary",
                   "let the client build the multipart body (curl -F, requests files=...): "
                   "it sets Content-Type: multipart/form-data; boundary=...")
    return b


def _bad(where: str, message: str, fix: str) -> Problem:
    return Problem(400, "invalid-multipart", "Invalid multipart body",
                   f"the multipart/form-data body is invalid: {message}",
                   [field_error(where, message, fix)])


def _form_error(name: str, message: str, fix: str) -> Problem:
    return Problem(422, "invalid-upload-form", "Invalid upload form",
                   f"form field {name!r}: {message}", [field_error(f"form.{name}", message, fix)])


def _format_of(content_type: str | None, filename: str | None) -> str:
    from spindlewatch.api.services.ingest import CONTENT_TYPES

    ct = (content_type or "").split(";")[0].strip().lower()
    if ct in CONTENT_TYPES:
        return CONTENT_TYPES[ct]
    if ct in ("", "application/octet-stream") and filename:
        low = filename.lower()
        for suffix, fmt in SUFFIX_FORMATS:
            if low.endswith(suffix):
                return fmt
    raise Problem(415, "unsupported-media-type", "Unsupported media type",
                  f"the file part ({filename or 'no name'}, Content-Type {ct or '(none)'}) is "
                  "not a trace format",
                  [field_error("form.file", f"Content-Type {ct or 'none'}, name {filename!r}",
                               "send the file part as text/csv, application/gzip (gzip CSV) or "
                               "application/vnd.apache.parquet, or name it *.csv, *.csv.gz or "
                               "*.parquet (curl -F 'file=@trace.csv;type=text/csv')")])


class _Receiver:
    """The parser callbacks: headers of each part, file bytes to disk, field bytes kept."""

    def __init__(self, out: FormUpload, sink: IO[bytes], limit: int, too_large: Problem
                 ) -> None:
        self.out = out
        self.sink = sink
        self.limit = limit
        self.too_large = too_large
        self.hash = hashlib.sha256()
        self.parts = 0
        self.header_name = b""
        self.header_value = b""
        self.disposition = b""
        self.part_type: str | None = None
        self.name = ""
        self.is_file = False
        self.value = bytearray()
        self.ended = False
        self.file_seen = False

    def callbacks(self) -> dict[str, Any]:
        return {"on_part_begin": self.part_begin, "on_part_data": self.part_data,
                "on_part_end": self.part_end, "on_header_field": self.header_field,
                "on_header_value": self.header_val, "on_header_end": self.header_end,
                "on_headers_finished": self.headers_finished, "on_end": self.end}

    def part_begin(self) -> None:
        self.parts += 1
        if self.parts > MAX_PARTS:
            raise _form_error("(parts)", f"more than {MAX_PARTS} parts",
                              f"send one part 'file' and at most the fields {META_FIELDS}")
        self.disposition, self.part_type, self.name = b"", None, ""
        self.value = bytearray()

    def header_field(self, data: bytes, start: int, end: int) -> None:
        self.header_name += data[start:end]

    def header_val(self, data: bytes, start: int, end: int) -> None:
        self.header_value += data[start:end]

    def header_end(self) -> None:
        name = self.header_name.strip().lower()
        if name == b"content-disposition":
            self.disposition = self.header_value
        elif name == b"content-type":
            self.part_type = self.header_value.decode("latin-1").strip()
        self.header_name = self.header_value = b""

    def headers_finished(self) -> None:
        kind, opts = parse_options_header(self.disposition)
        if kind != b"form-data" or b"name" not in opts:
            raise _bad("body", "a part without Content-Disposition: form-data; name=...",
                       "name every part (curl -F name=value)")
        self.name = opts[b"name"].decode("utf-8", "replace")
        filename = opts[b"filename"].decode("utf-8", "replace") if b"filename" in opts else None
        if self.name == FILE_FIELD:
            if self.file_seen:
                raise _form_error(FILE_FIELD, "two file parts",
                                  "send exactly one trace per upload, in the field 'file'")
            self.file_seen = self.is_file = True
            self.out.filename = filename
            self.out.fmt = _format_of(self.part_type, filename)
            return
        self.is_file = False
        if filename is not None:
            raise _form_error(self.name, "a file in a field other than 'file'",
                              "send the trace as -F file=@trace.csv (field name 'file')")
        if self.name not in META_FIELDS:
            raise _form_error(self.name, "unknown field",
                              f"send only 'file' and the fields {', '.join(META_FIELDS)}")
        if self.name in self.out.fields:
            raise _form_error(self.name, "given twice", "send each field once")

    def part_data(self, data: bytes, start: int, end: int) -> None:
        chunk = data[start:end]
        if self.is_file:
            self.out.size += len(chunk)
            if self.out.size > self.limit:
                raise self.too_large
            self.hash.update(chunk)
            self.sink.write(chunk)
            return
        self.value += chunk
        if len(self.value) > FIELD_MAX_BYTES:
            raise _form_error(self.name, f"longer than {FIELD_MAX_BYTES} bytes",
                              "send the short value the field takes (see the OpenAPI schema)")

    def part_end(self) -> None:
        if not self.is_file:
            try:
                self.out.fields[self.name] = self.value.decode("utf-8")
            except UnicodeDecodeError as e:
                raise _form_error(self.name, "not UTF-8 text", "send the value as text") from e

    def end(self) -> None:
        self.ended = True


async def receive(body: AsyncIterator[bytes], content_type: str, dest: Path, limit: int,
                  too_large: Problem) -> FormUpload:
    """Parse the multipart ``body`` as it arrives; the file part is written to ``dest``.

    limit : bytes the file part may have (413 ``too_large`` beyond); the whole body may have
    ``limit + FORM_SLACK_BYTES``. Not fsync'ed (as the raw path: a staging file).
    """
    boundary = boundary_of(content_type)
    out = FormUpload(path=dest)
    total = 0
    with open(dest, "wb") as f:
        rec = _Receiver(out, f, limit, too_large)
        parser = MultipartParser(boundary, rec.callbacks())  # type: ignore[arg-type]
        try:
            async for chunk in body:
                total += len(chunk)
                if total > limit + FORM_SLACK_BYTES:
                    raise too_large
                parser.write(chunk)
            parser.finalize()
        except MultipartParseError as e:
            raise _bad("body", str(e) or "malformed multipart body",
                       "send a well-formed multipart/form-data body (curl -F)") from e
    if not rec.ended:
        raise _bad("body", "the body ends before the closing boundary (truncated)",
                   "send the whole multipart body")
    if not rec.file_seen:
        raise _form_error(FILE_FIELD, "no file part",
                          "add the trace as -F file=@trace.csv (field name 'file')")
    out.sha256 = rec.hash.hexdigest()
    return out
