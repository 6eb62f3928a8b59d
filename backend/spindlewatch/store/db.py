"""The one engine + session factory of the service (SQLite or PostgreSQL).

SQLite runs in WAL mode with ``synchronous=FULL`` (every commit is fsync'ed before it returns,
so an acknowledgement given after a commit survives a power cut), foreign keys on, and a busy
timeout so the API thread and job threads can share the file. The schema is never created here:
``alembic upgrade head`` (see :func:`upgrade`) is the only way.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

REPO_ROOT = Path(__file__).resolve().parents[3]
_SYNCHRONOUS = ["FULL"]  # SQLite synchronous of the engines this process makes (see below)


def background_durability() -> None:
    """Make this process's SQLite engines commit with ``synchronous=NORMAL`` (no fsync per
    commit; the WAL is fsync'ed at checkpoints). Only for background processes whose commits
    acknowledge nothing to a client: the local job worker processes and the stream cutting
    process. WAL keeps every commit atomic and in order, so a power cut can only lose a suffix
    of their latest commits (a job row goes back to queued/running and is re-run at start-up, a
    cut is redone from the kept chunks), never half a transaction; and the next FULL commit of
    the API (a stream ack, an upload) fsyncs the WAL with everything before it. Why: with FULL
    each of their ~5 commits per segment job held the one SQLite write lock through an fsync
    (1-20 ms, more under load), and the stream group commit that acknowledges chunks queued
    behind them."""
    _SYNCHRONOUS[0] = "NORMAL"


def make_engine(url: str) -> Engine:
    """An engine for ``url`` with the durability pragmas applied to every SQLite connection
    (``synchronous=FULL``, or NORMAL after :func:`background_durability`)."""
    synchronous = _SYNCHRONOUS[0]
    kwargs: dict[str, Any] = {"future": True}
    if url.startswith("sqlite"):
        kwargs["connect_args"] = {"check_same_thread": False, "timeout": 30.0}
        path = url.split("///", 1)[-1]
        if path and path != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
    else:
        kwargs["pool_pre_ping"] = True
        kwargs["pool_size"] = 10
        kwargs["max_overflow"] = 20
    engine = create_engine(url, **kwargs)
    if url.startswith("sqlite"):

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_conn: Any, _record: Any) -> None:
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute(f"PRAGMA synchronous={synchronous}")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA busy_timeout=30000")
            cur.close()

    return engine


def sqlite_synchronous(url: str) -> int | None:
    """PRAGMA synchronous (2 FULL, 1 NORMAL) of a new SQLite connection this process makes for
    ``url``; None for another database. Shows which durability a process commits with."""
    if not url.startswith("sqlite"):
        return None
    engine = make_engine(url)
    try:
        with engine.connect() as c:
            return int(c.exec_driver_sql("PRAGMA synchronous").scalar_one())
    finally:
        engine.dispose()


class Database:
    """Engine + session factory; ``with db.session() as s:`` commits, or rolls back on error."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.engine = make_engine(url)
        self.factory = sessionmaker(self.engine, expire_on_commit=False)

    @contextmanager
    def session(self) -> Iterator[Session]:
        """A transaction: committed when the block ends normally, rolled back on an exception."""
        s = self.factory()
        try:
            yield s
            s.commit()
        except BaseException:
            s.rollback()
            raise
        finally:
            s.close()

    def dispose(self) -> None:
        """Close all pooled connections."""
        self.engine.dispose()


def alembic_config(url: str) -> Any:
    """The Alembic config of this repository pointed at ``url``."""
    from alembic.config import Config

    cfg = Config(str(REPO_ROOT / "alembic.ini"))
    cfg.set_main_option("script_location", str(REPO_ROOT / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    cfg.attributes["configure_logger"] = False
    return cfg


def upgrade(url: str, revision: str = "head") -> None:
    """Bring the schema at ``url`` to ``revision`` with Alembic (the only schema builder)."""
    from alembic import command

    command.upgrade(alembic_config(url), revision)
