"""Recover what a crashed recording holds: the core of `reindex_bag` (ROS-free).

A recorder killed mid-run leaves its storage file without what is written at close: for mcap the
summary and footer (so indexed readers refuse it) and, for both storages, ``metadata.yaml`` (so
``rosbags`` and ``ros2 bag`` refuse the folder). Everything before the kill that reached the file is
still there as complete records. Recovery reads those records in file order and stops at the
first incomplete one (a record or chunk cut by the kill); the result is rewritten as an ordinary
bag by the same writer the recorder uses, so every reader accepts it, and the crashed file is kept
beside it under a new name (nothing is deleted).

MCAP is parsed here directly (magic, then ``opcode u8 | length u64 | body`` records, little endian)
rather than through a reader that expects an intact file.
"""

from __future__ import annotations

import dataclasses
import pathlib
import shutil
import sqlite3
import struct
from collections import Counter
from typing import Iterator

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

MCAP_MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END, OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02
CRASHED_SUFFIX = ".crashed"


class BagRepairError(RuntimeError):
    """A file that is not a recoverable bag (the message names the file and the problem)."""


@dataclasses.dataclass
class Topic:
    name: str
    msgtype: str
    msgdef: str            # ros2msg text, dependencies included
    qos: str               # offered_qos_profiles as stored (YAML), '' if unknown
    serialization_format: str = "cdr"


@dataclasses.dataclass
class Recovered:
    """Complete messages found, in file order, and what could not be used."""

    storage: str
    topics: dict[int, Topic]
    messages: list[tuple[int, int, bytes]]          # (topic id, timestamp ns, CDR)
    dropped_bytes: int = 0                           # the incomplete tail
    dropped_chunks: int = 0                          # chunks cut or corrupt
    problems: list[str] = dataclasses.field(default_factory=list)

    def counts(self) -> dict[str, int]:
        c = Counter(tid for tid, _, _ in self.messages)
        return {t.name: c.get(tid, 0) for tid, t in self.topics.items()}


# --- MCAP ------------------------------------------------------------------------------------
class _Cursor:
    def __init__(self, buf: bytes | memoryview):
        self.buf, self.pos = memoryview(buf), 0

    def take(self, n: int) -> memoryview:
        if self.pos + n > len(self.buf):
            raise EOFError
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return struct.unpack("<H", self.take(2))[0]

    def u32(self) -> int:
        return struct.unpack("<I", self.take(4))[0]

    def u64(self) -> int:
        return struct.unpack("<Q", self.take(8))[0]

    def string(self) -> str:
        return bytes(self.take(self.u32())).decode()

    def left(self) -> int:
        return len(self.buf) - self.pos


def _records(buf: memoryview) -> Iterator[tuple[int, memoryview, int]]:
    """(opcode, body, end offset) of each complete record; stops before an incomplete one."""
    cur = _Cursor(buf)
    while cur.left() >= 9:
        start = cur.pos
        op = cur.take(1)[0]
        length = cur.u64()
        if length > cur.left():
            cur.pos = start
            return
        yield op, cur.take(length), cur.pos


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        try:
            from compression import zstd  # Python 3.14
        except ImportError:
            from backports import zstd
        return zstd.decompress(data)
    if compression == "lz4":
        from lz4.frame import decompress
        return decompress(data)
    raise ValueError(f"unknown chunk compression '{compression}'")


def _channel_qos(metadata: memoryview) -> str:
    cur = _Cursor(metadata)
    while cur.left():
        key, value = cur.string(), cur.string()
        if key == "offered_qos_profiles":
            return value
    return ""


def scan_mcap(path: pathlib.Path) -> Recovered:
    data = path.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise BagRepairError(f"{path}: not an mcap file (no mcap magic at the start)")
    schemas: dict[int, tuple[str, str]] = {}
    channels: dict[int, tuple[int, str, str, str]] = {}
    out = Recovered("mcap", {}, [])
    end = len(MCAP_MAGIC)

    def handle(op: int, body: memoryview, inside_chunk: bool) -> None:
        cur = _Cursor(body)
        if op == OP_SCHEMA:
            sid, name, encoding = cur.u16(), cur.string(), cur.string()
            text = bytes(cur.take(cur.u32())).decode()
            if encoding != "ros2msg":
                out.problems.append(f"schema {name}: encoding '{encoding}' (only ros2msg is recovered)")
            schemas[sid] = (name, text)
        elif op == OP_CHANNEL:
            cid, sid, topic, encoding = cur.u16(), cur.u16(), cur.string(), cur.string()
            channels[cid] = (sid, topic, encoding, _channel_qos(cur.take(cur.u32())))
        elif op == OP_MESSAGE:
            cid, _seq, log_time, _pub = cur.u16(), cur.u32(), cur.u64(), cur.u64()
            out.messages.append((cid, log_time, bytes(cur.take(cur.left()))))
        elif op == OP_CHUNK and not inside_chunk:
            _t0, _t1, size, _crc = cur.u64(), cur.u64(), cur.u64(), cur.u32()
            compression = cur.string()
            records = _decompress(bytes(cur.take(cur.u64())), compression, size)
            if len(records) != size:
                raise ValueError(f"chunk holds {len(records)} bytes, its header says {size}")
            inner = memoryview(records)
            parsed = list(_records(inner))
            if (parsed[-1][2] if parsed else 0) != len(inner):
                raise ValueError("chunk ends inside a record")
            for iop, ibody, _ in parsed:
                handle(iop, ibody, True)

    buf = memoryview(data)[len(MCAP_MAGIC):]
    intact = False
    for op, body, rec_end in _records(buf):
        end = len(MCAP_MAGIC) + rec_end
        if op in (OP_DATA_END, OP_FOOTER):
            intact = True  # what follows is the summary of an intact file
            break
        n_messages = len(out.messages)
        try:
            handle(op, body, False)
        except (EOFError, ValueError, UnicodeDecodeError, IndexError) as e:
            del out.messages[n_messages:]  # a corrupt record or chunk is dropped whole
            out.dropped_chunks += 1
            out.problems.append(f"record ending at byte {end}: {e}")
    out.dropped_bytes = 0 if intact else len(data) - end
    for cid, (sid, topic, encoding, qos) in channels.items():
        if sid not in schemas:
            out.problems.append(f"topic {topic}: its schema {sid} is missing; its messages are dropped")
            continue
        name, text = schemas[sid]
        out.topics[cid] = Topic(topic, name, text, qos, encoding)
    known = set(out.topics)
    kept = [m for m in out.messages if m[0] in known]
    if len(kept) != len(out.messages):
        out.problems.append(f"{len(out.messages) - len(kept)} messages of channels without a definition dropped")
    out.messages = kept
    return out


# --- sqlite3 ---------------------------------------------------------------------------------
def scan_sqlite(path: pathlib.Path) -> Recovered:
    """Committed rows of a rosbag2 sqlite3 file (the recorder commits every flush interval)."""
    try:
        # opened read-write, in place: sqlite rolls back a transaction the crash left open (its
        # journal is found by the file's name), which is exactly the part that cannot be recovered
        db = sqlite3.connect(path)
        cols = {r[1] for r in db.execute("PRAGMA table_info(topics)")}
        defs = {}
        if db.execute("SELECT name FROM sqlite_master WHERE name='message_definitions'").fetchone():
            defs = {t: d for t, d in db.execute("SELECT topic_type, encoded_message_definition FROM message_definitions")}
        qos_col = "offered_qos_profiles" if "offered_qos_profiles" in cols else "''"
        out = Recovered("sqlite3", {}, [])
        for tid, name, msgtype, fmt, qos in db.execute(f"SELECT id, name, type, serialization_format, {qos_col} FROM topics"):
            out.topics[tid] = Topic(name, msgtype, defs.get(msgtype, ""), qos or "", fmt)
        out.messages = [(t, ts, bytes(d)) for t, ts, d in
                        db.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id")]
        db.close()
    except sqlite3.DatabaseError as e:
        raise BagRepairError(f"{path}: not a readable sqlite3 bag ({e})") from None
    return out


# --- rewrite ---------------------------------------------------------------------------------
def _storage_file(bag: pathlib.Path) -> tuple[pathlib.Path, str]:
    if not bag.is_dir():
        raise BagRepairError(f"{bag}: not a bag directory")
    found = sorted(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))
    if not found:
        raise BagRepairError(f"{bag}: no .mcap or .db3 file to recover")
    if len(found) > 1:
        raise BagRepairError(f"{bag}: {len(found)} storage files ({[p.name for p in found]}); split bags "
                             "are not recovered")
    return found[0], "mcap" if found[0].suffix == ".mcap" else "sqlite3"


def _rihs01(msgtype: str, msgdef: str) -> str:
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(msgdef, msgtype))
    return store.hash_rihs01(msgtype)


def reindex(bag: pathlib.Path, force: bool = False) -> Recovered:
    """Rebuild ``bag`` in place from its complete records; the original file is kept as
    ``<name>.crashed``. Refuses an intact bag (one with ``metadata.yaml``) unless ``force``."""
    bag = pathlib.Path(bag)
    if (bag / "metadata.yaml").exists() and not force:
        raise BagRepairError(f"{bag}: has a metadata.yaml already (an intact bag); pass --force to rebuild it")
    src, storage = _storage_file(bag)
    found = scan_mcap(src) if storage == "mcap" else scan_sqlite(src)
    for tid, t in list(found.topics.items()):
        if not t.msgdef:
            found.problems.append(f"topic {t.name}: no message definition stored; dropped")
            del found.topics[tid]
    found.messages = [m for m in found.messages if m[0] in found.topics]
    kept = src.with_name(src.name + CRASHED_SUFFIX)
    if kept.exists():
        raise BagRepairError(f"{kept} exists already (an earlier recovery?): move it away first")
    src.rename(kept)
    meta = bag / "metadata.yaml"
    if meta.exists():
        meta.rename(meta.with_name("metadata.yaml" + CRASHED_SUFFIX))
    tmp = bag.with_name(bag.name + ".reindex")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        writer = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3)
        writer.open()
        conns = {}
        for tid, t in found.topics.items():
            conns[tid] = writer.add_connection(t.name, t.msgtype, msgdef=t.msgdef, rihs01=_rihs01(t.msgtype, t.msgdef),
                                               serialization_format=t.serialization_format,
                                               offered_qos_profiles=parse_qos(t.qos) if t.qos else [])
        for tid, ts, data in found.messages:
            writer.write(conns[tid], ts, data)
        writer.close()
        written = tmp / f"{tmp.name}{src.suffix}"
        written.rename(src)
        # metadata.yaml names the file after the temporary folder: name the real one
        (tmp / "metadata.yaml").write_text((tmp / "metadata.yaml").read_text().replace(written.name, src.name))
        (tmp / "metadata.yaml").rename(meta)
        tmp.rmdir()
    except Exception:
        shutil.rmtree(tmp, ignore_errors=True)
        src.unlink(missing_ok=True)
        kept.rename(src)
        raise
    return found
