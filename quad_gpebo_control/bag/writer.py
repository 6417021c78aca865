"""``BagWriter``: a rosbag2 (metadata version 9, Jazzy) writer that survives crashes.

A thin layer over :class:`rosbags.rosbag2.Writer` that adds what a recorder
needs:

* it never overwrites: the bag directory must not exist (:class:`BagError`);
* ``with BagWriter(...)`` *closes* the bag (index, footer, ``metadata.yaml``)
  on normal exit **and** on an exception -- rosbags' own context manager
  aborts on an exception and leaves nothing readable;
* optional SIGINT / SIGTERM handling (``handle_signals=True``, main thread
  only): the signal becomes ``KeyboardInterrupt`` / ``SystemExit`` raised
  *between* two writes (never in the middle of one), so the ``with`` block
  closes the bag cleanly. Nodes that own their signal handling (the recorder)
  leave it off;
* periodic flushing so that a SIGKILL loses at most ``flush_interval``
  seconds of data (see below).

Where the data reach the disk
-----------------------------
MCAP: rosbags buffers messages in an in-memory chunk and writes a chunk only
when it exceeds 1 MiB (about 6 s of the whole contract at 500 Hz), and the file
object is buffered on top of that. ``flush()`` closes the pending chunk
(writing the chunk and its message indexes) and flushes the file, so after it
every message written so far is in a complete chunk in the OS page cache
(``fsync=True`` also forces it to the device, for power loss rather than
process death). ``write()`` calls it when ``flush_interval`` has elapsed since
the last flush and callers with idle periods can call :meth:`maybe_flush`
from a timer. After a SIGKILL the file has no summary or footer -- rosbags
cannot open it, ``repair_bag`` rebuilds it from the complete chunks.

sqlite3: rosbags keeps one transaction open until ``close()``, so a SIGKILL
would lose *everything*. ``flush()`` commits that transaction (the next
insert opens a new one), so committed data survive; the uncommitted tail
is rolled back by SQLite from its journal. ``metadata.yaml`` is written only
on close -- ``repair_bag`` rebuilds it. With ``fsync=False`` (default) the
connection runs ``PRAGMA synchronous=OFF`` (like rosbag2's default): committed
data survive a process crash but not necessarily an OS crash or power loss.

Both: ``flush_interval`` (default 0.5 s) bounds what a SIGKILL loses, *provided
messages keep arriving or someone calls maybe_flush()*; the flush happens in
the writing thread, there is no background thread. Flushing relies on two
rosbags 0.11 internals (``McapWriter.close_chunk``/``bio`` and
``Sqlite3Writer.conn``); they are checked at open and a warning is emitted if
they are missing (then MCAP flushes every 1 MiB and sqlite3 only at close).

Not thread-safe: call write / flush / close from one thread.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
import warnings
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Self

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

from ..errors import BagError
from .qos import default_offered_qos

__all__ = [
    "STORAGES",
    "BagWriter",
    "jazzy_typestore",
    "storage_file",
]

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_SUFFIX = {"mcap": ".mcap", "sqlite3": ".db3"}
_NO_SIGNAL = 0


@lru_cache(maxsize=1)
def jazzy_typestore():
    """The rosbags typestore of ROS 2 Jazzy's standard interfaces (cached, ~0.2 s)."""
    return get_typestore(Stores.ROS2_JAZZY)


def storage_file(bag_dir: Path | str, storage: str) -> Path:
    """The storage file rosbags writes inside ``bag_dir`` (named after the directory)."""
    bag_dir = Path(bag_dir)
    return bag_dir / f"{bag_dir.name}{_SUFFIX[storage]}"


class BagWriter:
    """Write a rosbag2 bag (version 9) in MCAP (default) or sqlite3 storage.

    Usage::

        with BagWriter("bags/run-1", storage="mcap") as bag:
            bag.add_topic("/quad/pose", "geometry_msgs/msg/PoseStamped", [qos])
            bag.write("/quad/pose", t_ns, cdr_bytes)

    Parameters
    ----------
    path : Path or str
        Bag directory to create; it must not exist (parents are created).
    storage : {"mcap", "sqlite3"}
        Storage plug-in.
    flush_interval : float or None
        Seconds between forced flushes (data on disk); ``None`` disables
        time-based flushing.
    fsync : bool
        Also ``os.fsync`` (MCAP) / ``synchronous=FULL`` (sqlite3) on flush.
    handle_signals : bool
        Inside ``with``, turn SIGINT/SIGTERM into
        ``KeyboardInterrupt``/``SystemExit`` at a write boundary.
    typestore : rosbags typestore, optional
        Definitions and type hashes (default: ROS 2 Jazzy).
    compress : bool
        zstd-compress the storage (MCAP chunks; sqlite3 per message).
    """

    def __init__(
        self,
        path: Path | str,
        *,
        storage: str = "mcap",
        flush_interval: float | None = 0.5,
        fsync: bool = False,
        handle_signals: bool = False,
        typestore=None,
        compress: bool = False,
    ) -> None:
        if storage not in STORAGES:
            raise BagError(f"unknown bag storage {storage!r}; expected one of {sorted(STORAGES)}")
        if flush_interval is not None and not flush_interval > 0:
            raise BagError(f"flush_interval must be > 0 or None, got {flush_interval!r}")
        self.path = Path(path)
        self.storage = storage
        self.flush_interval = flush_interval
        self.fsync = fsync
        self.handle_signals = handle_signals
        self.typestore = typestore or jazzy_typestore()
        self.compress = compress
        self.counts: dict[str, int] = {}
        self.flushes = 0
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self._closed = False
        self._last_flush = 0.0
        self._can_flush = False
        self._in_write = False
        self._pending_signal = _NO_SIGNAL
        self._old_handlers: dict[int, object] = {}

    # ------------------------------------------------------------------ lifecycle
    @property
    def storage_path(self) -> Path:
        """The ``.mcap`` / ``.db3`` file inside the bag directory."""
        return storage_file(self.path, self.storage)

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    def open(self) -> BagWriter:
        if self._writer is not None or self._closed:
            raise BagError(f"bag {self.path} was already opened")
        if self.path.exists():
            raise BagError(f"bag directory {self.path} exists already; refusing to overwrite it")
        writer = Writer(self.path, version=9, storage_plugin=STORAGES[self.storage])
        if self.compress:  # MCAP: zstd chunk compression ("storage" mode), read by rosbag2 and mcap alike
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        try:
            writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f"cannot create bag {self.path}: {exc}") from exc
        self._writer = writer
        self._setup_flushing()
        self._last_flush = time.monotonic()
        return self

    def _setup_flushing(self) -> None:
        st = self._writer.storage
        if self.storage == "mcap":
            self._can_flush = all(hasattr(st, a) for a in ("close_chunk", "chunk", "bio"))
        else:
            self._can_flush = hasattr(st, "conn")
            if self._can_flush:
                st.conn.execute("PRAGMA synchronous=FULL" if self.fsync else "PRAGMA synchronous=OFF")
        if not self._can_flush:
            warnings.warn(
                f"rosbags internals changed: cannot force flushes of {self.storage} bags; "
                "a SIGKILL may lose more than flush_interval",
                RuntimeWarning,
                stacklevel=3,
            )

    def close(self) -> None:
        """Write index, footer and ``metadata.yaml``. Idempotent."""
        if self._writer is None:
            self._closed = True
            return
        writer, self._writer = self._writer, None
        self._closed = True
        try:
            if self.storage == "mcap" and self._can_flush:
                self._close_mcap_chunk(writer.storage)  # avoid rosbags' empty-chunk timestamps
            writer.close()
        except BaseException as exc:
            with contextlib.suppress(Exception):  # best effort: the original error matters
                writer.abort()
            if isinstance(exc, Exception):
                raise BagError(f"closing bag {self.path} failed: {exc}") from exc
            raise

    def __enter__(self) -> Self:
        if self._writer is None:
            self.open()
        if self.handle_signals:
            self._install_signal_handlers()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            self.close()  # on exceptions too: keep what was written
        finally:
            self._restore_signal_handlers()
        return False

    # ------------------------------------------------------------------ topics
    def add_topic(
        self,
        name: str,
        msgtype: str,
        offered_qos: Sequence[Qos] | Qos | None = None,
        *,
        msgdef: str | None = None,
        type_hash: str | None = None,
    ) -> Connection:
        """Register a topic. ``offered_qos``: the publishers' profiles (rosbags ``Qos``).

        ``msgdef`` / ``type_hash`` are needed only for types the typestore does
        not know. Adding the same name twice with the same type returns the
        existing connection; with another type it raises :class:`BagError`.
        """
        if self._writer is None:
            raise BagError(f"bag {self.path} is not open")
        if name in self._connections:
            conn = self._connections[name]
            if conn.msgtype != msgtype:
                raise BagError(f"topic {name} already added with type {conn.msgtype}, not {msgtype}")
            return conn
        if offered_qos is None:
            profiles: list[Qos] = [default_offered_qos()]
        elif isinstance(offered_qos, Qos):
            profiles = [offered_qos]
        else:
            profiles = list(offered_qos)
        kwargs = {}
        if msgdef is not None and type_hash is not None:
            kwargs = {"msgdef": msgdef, "rihs01": type_hash}
        elif msgtype in self.typestore.fielddefs:
            kwargs = {"typestore": self.typestore}
        else:
            raise BagError(f"unknown message type {msgtype!r}: pass msgdef and type_hash")
        try:
            conn = self._writer.add_connection(name, msgtype, offered_qos_profiles=profiles, **kwargs)
        except WriterError as exc:
            raise BagError(f"cannot add topic {name} to {self.path}: {exc}") from exc
        self._connections[name] = conn
        self.counts[name] = 0
        return conn

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type of the topics added so far."""
        return {name: conn.msgtype for name, conn in self._connections.items()}

    def type_hash(self, name: str) -> str:
        return self._connections[name].digest

    # ------------------------------------------------------------------ writing
    def write(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """Append one CDR-serialised message with timestamp ``t_ns`` (ns)."""
        writer = self._writer
        if writer is None:
            raise BagError(f"bag {self.path} is not open")
        try:
            conn = self._connections[topic]
        except KeyError:
            raise BagError(f"topic {topic} was not added to bag {self.path}") from None
        self._in_write = True
        try:
            writer.write(conn, t_ns, data)
            self.counts[topic] += 1
            if self.flush_interval is not None and time.monotonic() - self._last_flush >= self.flush_interval:
                self.flush()
        finally:
            self._in_write = False
            if self._pending_signal:
                self._raise_pending_signal()

    def maybe_flush(self) -> bool:
        """Flush if ``flush_interval`` has elapsed since the last flush (call from a timer)."""
        if self._writer is None or self.flush_interval is None:
            return False
        if time.monotonic() - self._last_flush < self.flush_interval:
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Put every message written so far into the file (complete chunk / committed)."""
        writer = self._writer
        if writer is None:
            return
        self._last_flush = time.monotonic()
        if not self._can_flush:
            return
        st = writer.storage
        if self.storage == "mcap":
            self._close_mcap_chunk(st)
            st.bio.flush()
            if self.fsync:
                os.fsync(st.bio.fileno())
        else:
            st.conn.commit()
        self.flushes += 1

    @staticmethod
    def _close_mcap_chunk(st) -> None:
        chunk = st.chunk
        if not chunk.bio.tell():
            return
        if not chunk.msgs:
            # only schema/channel records: MCAP wants start = end = 0 for such a chunk
            chunk.message_start_time = 0
            chunk.message_end_time = 0
        st.close_chunk()

    # ------------------------------------------------------------------ custom data
    def set_custom_data(self, key: str, value: str) -> None:
        """Store a string in ``metadata.yaml``'s ``custom_data``."""
        if self._writer is None:
            raise BagError(f"bag {self.path} is not open")
        self._writer.set_custom_data(key, str(value))

    # ------------------------------------------------------------------ signals
    def _install_signal_handlers(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old_handlers[sig] = signal.signal(sig, self._on_signal)

    def _restore_signal_handlers(self) -> None:
        for sig, handler in self._old_handlers.items():
            signal.signal(sig, handler)
        self._old_handlers.clear()

    def _on_signal(self, signum, _frame) -> None:
        self._pending_signal = signum
        if not self._in_write:
            self._raise_pending_signal()

    def _raise_pending_signal(self) -> None:
        signum, self._pending_signal = self._pending_signal, _NO_SIGNAL
        self._restore_signal_handlers()  # a second signal acts as usual
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + signum)
