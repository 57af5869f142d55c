"""Read rosbag2 bags (MCAP or sqlite3 directories, or a bare ``.mcap`` / ``.db3`` file) as raw CDR messages.

Every failure becomes one :class:`~mono3d_ros.errors.UserError` line: a missing path, something that is not
a bag, unreadable metadata, an unknown topic, and a truncated or corrupt file.  A truncated MCAP (a recorder
killed before it wrote the summary and footer) is refused when the bag is opened, before anything is
published; rosbags checks the footer magic first, so no prefix of it is ever replayed half-way.  A corrupt
record found later while iterating also raises ``UserError``, after the messages before it were yielded.

A rosbag2 directory that lacks ``metadata.yaml`` but holds exactly one ``.mcap`` or ``.db3`` file (a recorder
that died before closing) is read from that file.
"""
from __future__ import annotations

import sqlite3
import struct
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Iterator, Sequence

import apsw
from rosbags.interfaces import Connection, ConnectionExtRosbag2, Qos
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError

from mono3d_ros.errors import UserError

try:  # what rosbags decompresses zstd chunks with on Python < 3.14
    from backports.zstd import ZstdError
except ImportError:  # pragma: no cover - Python >= 3.14
    from compression.zstd import ZstdError

_STORAGE_SUFFIXES = (".mcap", ".db3")
# What rosbags (and the apsw/sqlite3, lz4, zstd code under it) raises on damaged files, found by fuzzing
# test bags with cut and flipped bytes: its own ReaderError, but also bare asserts, size overflows and
# MemoryError (a damaged record length asks for an impossible buffer).
_CORRUPT_FILE_ERRORS = (ReaderError, apsw.Error, sqlite3.Error, struct.error, ZstdError, LookupError, TypeError,
                        ValueError, ArithmeticError, AssertionError, EOFError, RuntimeError, MemoryError)


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: name, ``pkg/msg/Name`` type, message count and offered QoS profiles."""

    name: str
    msgtype: str
    count: int
    qos: tuple[Qos, ...]


@dataclass(frozen=True)
class RawMessage:
    """One stored message: topic, type, log time (ns) and the untouched CDR bytes."""

    topic: str
    msgtype: str
    stamp_ns: int
    data: bytes


@contextmanager
def _as_user_error(path: Path) -> Iterator[None]:
    """Turn what rosbags raises for a bad file into one line naming the bag."""
    try:
        yield
    except _CORRUPT_FILE_ERRORS as exc:
        detail = (str(exc).strip().splitlines() or [f"damaged file ({type(exc).__name__})"])[0].rstrip(".")
        if "end magic" in detail:  # rosbags' message when the footer is missing
            detail = "truncated MCAP file, no footer (was the recorder killed before closing it?)"
        raise UserError(f"cannot read bag {path}: {detail}") from None
    except OSError as exc:
        raise UserError(f"cannot read bag {path}: {exc.strerror or exc}") from None


def _storage_path(path: Path) -> Path:
    """The path rosbags should open: the bag itself, or the single storage file of a bag without metadata."""
    if not path.exists():
        raise UserError(f"bag {path} does not exist")
    if path.is_dir():
        if (path / "metadata.yaml").exists():
            return path
        files = sorted(p for p in path.iterdir() if p.suffix in _STORAGE_SUFFIXES)
        if len(files) == 1:
            return files[0]
        raise UserError(f"{path} is not a rosbag2 directory (no metadata.yaml and "
                        f"{'no' if not files else 'several'} .mcap/.db3 files)")
    if path.suffix not in _STORAGE_SUFFIXES:
        raise UserError(f"{path} is not a bag (expected a rosbag2 directory, a .mcap or a .db3 file)")
    return path


class BagReader:
    """An open bag: ``topics``, ``start_ns``/``end_ns`` and ``messages(...)`` in log-time order."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        with _as_user_error(self.path):
            self._reader = Reader(_storage_path(self.path))
            self._reader.open()
        self._connections: dict[str, list[Connection]] = {}
        for connection in self._reader.connections:
            self._connections.setdefault(connection.topic, []).append(connection)
        self.topics: dict[str, TopicInfo] = {
            topic: TopicInfo(topic, conns[0].msgtype, sum(c.msgcount for c in conns), _offered_qos(conns))
            for topic, conns in sorted(self._connections.items())}
        self.start_ns = self._reader.start_time if self._reader.message_count else 0
        self.end_ns = self._reader.end_time if self._reader.message_count else 0
        self.message_count = self._reader.message_count

    @property
    def duration_s(self) -> float:
        """Seconds from the first to the last message."""
        return max(0, self.end_ns - self.start_ns) / 1e9

    def describe(self) -> list[str]:
        """Human-readable lines: duration, message count, and each topic's type, count and offered QoS."""
        out = [f"{self.path}: {self.message_count} messages, {self.duration_s:.3f} s"]
        for info in self.topics.values():
            qos = ", ".join(sorted({f"{q.reliability.name.lower()}/{q.durability.name.lower()}" for q in info.qos}))
            out.append(f"  {info.name}  {info.msgtype}  {info.count} msgs  qos: {qos or 'not recorded'}")
        return out

    def check_topics(self, topics: Sequence[str]) -> None:
        """Raise ``UserError`` for a requested topic the bag does not have."""
        missing = [t for t in topics if t not in self.topics]
        if missing:
            raise UserError(f"topic {', '.join(missing)} not in bag {self.path} "
                            f"(it has: {', '.join(self.topics) or 'no topics'})")

    def messages(self, topics: Sequence[str] | None = None, start_offset_s: float = 0.0,
                 duration_s: float | None = None) -> Iterator[RawMessage]:
        """Messages of ``topics`` (all if None) from ``start_offset_s`` after the bag start, for ``duration_s``."""
        if start_offset_s < 0 or (duration_s is not None and duration_s < 0):
            raise UserError("start offset and duration must not be negative")
        if topics:
            self.check_topics(topics)
        chosen = [c for t in (topics or self.topics) for c in self._connections[t]]
        start = self.start_ns + int(round(start_offset_s * 1e9))
        stop = None if duration_s is None else start + int(round(duration_s * 1e9))
        return self._iterate(chosen, start, stop)

    def _iterate(self, connections: list[Connection], start: int, stop: int | None) -> Iterator[RawMessage]:
        with _as_user_error(self.path):
            for connection, stamp, data in self._reader.messages(connections, start=start, stop=stop):
                yield RawMessage(connection.topic, connection.msgtype, stamp, bytes(data))

    def close(self) -> None:
        """Close the underlying files."""
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _offered_qos(connections: Sequence[Connection]) -> tuple[Qos, ...]:
    return tuple(q for c in connections if isinstance(c.ext, ConnectionExtRosbag2)
                 for q in c.ext.offered_qos_profiles)
