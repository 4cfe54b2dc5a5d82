"""rosbag2 files through ``rosbags``: a Jazzy typestore that also knows our own message types.

Custom types are registered from the installed ``.msg`` text, which gives the same RIHS01 hashes
rosidl generates, so ``ros2 bag info/play`` on a real install reads these bags.
"""

from __future__ import annotations

import importlib
import pathlib

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rosbags.rosbag2 import Reader, Writer
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore


def typestore_for(msgtypes: list[str]) -> Typestore:
    """Jazzy's standard types plus any ``pkg/msg/Name`` found in an installed package share."""
    store = get_typestore(Stores.ROS2_JAZZY)
    extra: dict = {}
    for t in msgtypes:
        if t in store.fielddefs:
            continue
        pkg, _, name = t.split("/")
        try:
            path = pathlib.Path(get_package_share_directory(pkg), "msg", f"{name}.msg")
        except PackageNotFoundError:
            raise ValueError(f"message type {t}: package '{pkg}' is not in the ament index") from None
        extra.update(get_types_from_msg(path.read_text(), t))
    store.register(extra)
    return store


def import_msg_type(name: str) -> type:
    """'sensor_msgs/msg/JointState' -> the rclpy message class."""
    parts = name.split("/")
    if len(parts) != 3:
        raise ValueError(f"message type '{name}': expected 'package/msg/Name'")
    return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])


def bag_qos(reliable: bool, depth: int = 10, transient_local: bool = False) -> Qos:
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE, zero, zero,
               QosLiveliness.AUTOMATIC, zero, False)


def flush(writer: Writer) -> None:
    """Make everything written so far survive a crash of this process.

    rosbags writes at close only what makes a bag readable; until then mcap keeps the open chunk
    (up to 1 MiB) in memory and sqlite3 one open transaction. Closing the chunk (and flushing the
    file) or committing puts every message so far in the file as complete records, which
    ``reindex_bag`` recovers. Reaches into rosbags' storage writers (pinned version)."""
    storage = writer.storage
    if storage is None:
        return
    if hasattr(storage, "close_chunk"):          # mcap
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
    elif hasattr(storage, "conn"):               # sqlite3
        storage.conn.commit()
    else:
        raise TypeError(f"bag_io.flush: unknown rosbags storage writer {type(storage).__name__}")


STORAGE_IDS = {"mcap": b"\x89MCAP0\r\n", "sqlite3": b"SQLite format 3\x00"}


class BagError(ValueError):
    """A bag that cannot be played or replayed; the message names the bag and the problem."""


def open_bag(path: str | pathlib.Path) -> Reader:
    """An opened ``rosbags`` Reader, after the checks that turn a bad bag into one clear message:
    the folder, its metadata.yaml, the storage id against the files' actual format, every listed
    file, and every message type (known to Jazzy or installed, so it can be deserialised)."""
    bag = pathlib.Path(path)
    if not bag.exists():
        raise BagError(f"{bag}: no such bag")
    if not bag.is_dir():
        raise BagError(f"{bag}: a bag is a directory (the one given to record_bag), not a file")
    meta_path = bag / "metadata.yaml"
    if not meta_path.exists():
        hint = " (a recording that crashed? `reindex_bag` recovers it)" if any(
            p.suffix in (".mcap", ".db3") for p in bag.iterdir()) else ""
        raise BagError(f"{bag}: no metadata.yaml{hint}")
    import yaml
    try:
        info = yaml.safe_load(meta_path.read_text())["rosbag2_bagfile_information"]
        storage, files = info["storage_identifier"], list(info["relative_file_paths"])
    except Exception as e:  # noqa: BLE001 - any malformed YAML or structure
        raise BagError(f"{meta_path}: not rosbag2 metadata ({type(e).__name__}: {e})") from None
    if storage not in STORAGE_IDS:
        raise BagError(f"{meta_path}: storage_identifier '{storage}' is not one of {sorted(STORAGE_IDS)}")
    for name in files:
        f = bag / name
        if not f.is_file():
            raise BagError(f"{meta_path}: lists {name}, which is not in the bag")
        with f.open("rb") as fh:
            head = fh.read(16)
        if not head.startswith(STORAGE_IDS[storage]):
            actual = next((k for k, magic in STORAGE_IDS.items() if head.startswith(magic)), "neither mcap nor sqlite3")
            raise BagError(f"{f}: metadata.yaml says storage '{storage}', the file is {actual}")
    reader = Reader(bag)
    try:
        reader.open()
    except Exception as e:  # noqa: BLE001 - rosbags raises several types for damaged storage
        raise BagError(f"{bag}: its storage cannot be read ({type(e).__name__}: {e}); a truncated file "
                       "can be recovered with `reindex_bag --force`") from None
    try:
        typestore_for([c.msgtype for c in reader.connections])
        for c in reader.connections:
            import_msg_type(c.msgtype)
    except (ValueError, ImportError, AttributeError) as e:
        reader.close()
        raise BagError(f"{bag}: unknown message type ({e})") from None
    return reader


def bag_messages(reader: Reader, connections: list, bag: str | pathlib.Path):
    """``reader.messages``, with damage found only while reading (after a clean open) raised as
    BagError."""
    try:
        yield from reader.messages(connections=connections)
    except Exception as e:  # noqa: BLE001 - rosbags raises several types for damaged storage
        raise BagError(f"{bag}: damaged storage ({type(e).__name__}: {e}); try `reindex_bag --force`") from None
