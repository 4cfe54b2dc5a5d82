"""Conversions between the ROS-free core's arrays and ROS messages (the only place both meet)."""

from __future__ import annotations

import array
from collections.abc import Sequence
from functools import reduce

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message
from sensor_msgs.msg import PointCloud2, PointField

CLOUD_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("ring", "<u2"), ("_pad", "<u2")])


def stamp(t: float) -> Time:
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def to_seconds(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


def make_cloud(points: np.ndarray, rings: np.ndarray, frame: str, t: float) -> PointCloud2:
    """x, y, z (float32) and ring (uint16), 16 bytes a point, as Velodyne drivers lay it out."""
    arr = np.zeros(len(points), dtype=CLOUD_DTYPE)
    arr["x"], arr["y"], arr["z"] = points[:, 0], points[:, 1], points[:, 2]
    arr["ring"] = rings
    msg = PointCloud2()
    msg.header.frame_id, msg.header.stamp = frame, stamp(t)
    msg.height, msg.width = 1, len(points)
    msg.fields = [PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1),
                  PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
                  PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1),
                  PointField(name="ring", offset=12, datatype=PointField.UINT16, count=1)]
    msg.is_bigendian, msg.point_step = False, CLOUD_DTYPE.itemsize
    msg.row_step, msg.is_dense = CLOUD_DTYPE.itemsize * len(points), True
    msg.data = arr.tobytes()
    return msg


def read_cloud_xyz(msg: PointCloud2) -> np.ndarray:
    """xyz [N, 3] float32 of any PointCloud2 with float32 x, y, z fields (other fields skipped)."""
    offs = {f.name: f.offset for f in msg.fields if f.datatype == PointField.FLOAT32}
    missing = [k for k in "xyz" if k not in offs]
    if missing:
        raise ValueError(f"PointCloud2 lacks float32 field(s) {missing}")
    if msg.is_bigendian:
        raise ValueError("big-endian PointCloud2 is not supported")
    n = msg.width * msg.height
    dt = np.dtype({"names": list("xyz"), "formats": ["<f4"] * 3, "offsets": [offs[k] for k in "xyz"],
                   "itemsize": msg.point_step})
    buf = np.frombuffer(bytes(msg.data), dtype=dt, count=n)
    return np.stack([buf["x"], buf["y"], buf["z"]], -1)


# --- messages serialised once, refilled in their bytes -----------------------------------------
# rclpy's publish() of a message object converts it to C field by field (~28 us for an Odometry);
# publish() of its serialised bytes costs ~5 us. The bridge publishes five state messages every
# period, so it keeps each one serialised and rewrites only the bytes of the values that change.

_MARKS = (0x41, 0x5A)  # the bytes marked values are made of; the template's own values are all zero
_MARK_ATTEMPTS = 5  # markings of a field before its bytes are taken not to be found


def _step(obj, part: str):
    return obj[int(part)] if part.isdigit() else getattr(obj, part)  # "transforms.3.transform": an element


def _get(msg, path: str):
    return reduce(_step, path.split("."), msg)


def _set(msg, path: str, value) -> None:
    *head, last = path.split(".")
    setattr(reduce(_step, head, msg), last, value)


def _fill(old, dtype: np.dtype, byte: int):
    """A value of the field's own kind and length, every byte of it ``byte`` (bool: True/False)."""
    n = 1 if np.isscalar(old) or isinstance(old, bool) else len(old)
    if dtype == np.bool_:
        vals = [bool(byte)] * n
    else:
        vals = np.frombuffer(bytes([byte]) * (n * dtype.itemsize), dtype).tolist()
    if np.isscalar(old) or isinstance(old, bool):
        return vals[0]
    if isinstance(old, array.array):
        return array.array(old.typecode, vals)
    if isinstance(old, np.ndarray):
        return np.array(vals, dtype=old.dtype)
    return vals


class SerializedTemplate:
    """One message serialised once; named slots of fixed-size fields rewritten in its bytes.

    No CDR layout is assumed: each slot's bytes are found by serialising the message again with that
    field marked (twice, with different bytes) and taking the bytes that carry the marks, which must
    be contiguous and exactly as many as the values. Sequences keep the length they have in ``msg``;
    strings are fixed at construction. ``msg`` is used up: its slot fields are zeroed.
    """

    def __init__(self, msg, slots: dict[str, tuple[Sequence[str], str]]) -> None:
        dtypes = {name: np.dtype(dt) for name, (_, dt) in slots.items()}
        for name, (paths, _) in slots.items():
            for path in paths:
                _set(msg, path, _fill(_get(msg, path), dtypes[name], 0))
        base = np.frombuffer(serialize_message(msg), np.uint8)
        if base[1] != 1:
            raise RuntimeError("serialize_message gave big-endian CDR; the templates write little-endian")
        self._buf = bytearray(base.tobytes())
        self._views: dict[str, np.ndarray] = {}
        for name, (paths, _) in slots.items():
            dt = dtypes[name].newbyteorder("<") if dtypes[name].itemsize > 1 else dtypes[name]
            start = end = None
            for path in paths:
                old = _get(msg, path)
                n = (1 if np.isscalar(old) or isinstance(old, bool) else len(old)) * dt.itemsize
                # alignment padding is not cleared by the serialiser (it differs between calls), so
                # a field's bytes are those that carry the marks, not those that differ. Padding can
                # carry them too, by chance or left from the call before (the bridge failed to start
                # 1 time in ~35 in the fault harness: "transforms.11.header.stamp.nanosec is not 4
                # contiguous bytes"): marked again, the field's bytes carry the marks every time.
                for _ in range(_MARK_ATTEMPTS):
                    marked = []
                    for mark in _MARKS:
                        _set(msg, path, _fill(old, dtypes[name], 1 if dt == np.bool_ else mark))
                        marked.append(np.frombuffer(serialize_message(msg), np.uint8))
                    _set(msg, path, old)
                    if any(len(m) != len(base) for m in marked):
                        raise RuntimeError(f"slot '{name}': field '{path}' changes the message's size")
                    hits = (base == 0) & np.logical_and.reduce(
                        [m == (1 if dt == np.bool_ else mark) for m, mark in zip(marked, _MARKS)])
                    changed = np.flatnonzero(hits)
                    if len(changed) == n and changed[-1] - changed[0] + 1 == n and (end is None or changed[0] == end):
                        break
                else:
                    raise RuntimeError(f"slot '{name}': field '{path}' is not {n} contiguous bytes after the last")
                start = changed[0] if start is None else start
                end = changed[-1] + 1
            self._views[name] = np.frombuffer(self._buf, dt, (end - start) // dt.itemsize, start)

    def __setitem__(self, name: str, values) -> None:
        self._views[name][...] = values

    def set_stamp(self, t: float | Time, name: str = "stamp") -> None:
        """A builtin_interfaces/Time slot declared as ``'i4'`` over (sec, nanosec); ``t`` in seconds
        or as a Time already converted (one conversion for several messages of a period)."""
        st = t if isinstance(t, Time) else stamp(t)
        self._views[name][...] = (st.sec, st.nanosec)

    def serialized(self) -> bytes:
        return bytes(self._buf)

    def group(self, names: Sequence[str]) -> "SlotGroup":
        """Several slots of one dtype as one array, filled with one numpy assignment (the slots of
        the repeated elements of a sequence, e.g. every transform's rotation in a TFMessage)."""
        return SlotGroup(self._buf, [self._views[n] for n in names])


class SlotGroup:
    """Slots of one dtype anywhere in a template's bytes, written together: ``values`` [n, k] go to
    the n slots of k values each. Each slot's offset must be a whole number of items from the
    first's (CDR aligns every primitive to its size, so those of one type are; checked)."""

    def __init__(self, buf: bytearray, views: Sequence[np.ndarray]) -> None:
        dt = views[0].dtype
        if any(v.dtype != dt for v in views):
            raise RuntimeError("SlotGroup: slots of different dtypes")
        base = np.frombuffer(buf, np.uint8).__array_interface__["data"][0]
        starts = [v.__array_interface__["data"][0] - base for v in views]
        r = starts[0] % dt.itemsize
        if any(s % dt.itemsize != r for s in starts):
            raise RuntimeError("SlotGroup: slots not aligned to a common item grid")
        self._flat = np.frombuffer(buf, dt, (len(buf) - r) // dt.itemsize, r)
        self.index = np.concatenate([(s - r) // dt.itemsize + np.arange(v.size) for s, v in zip(starts, views)])
        self.shape = (len(views), views[0].size)

    def __setitem__(self, _: type(Ellipsis), values) -> None:
        self._flat[self.index] = np.broadcast_to(values, self.shape).ravel()


class TfSerializer:
    """A tf2_msgs/TFMessage of fixed (parent, child) frame pairs, serialised once: per publication
    one assignment each for the stamps, the rotations and (optionally) the translations."""

    def __init__(self, frames: Sequence[tuple[str, str]]) -> None:
        from geometry_msgs.msg import TransformStamped
        from tf2_msgs.msg import TFMessage

        msg = TFMessage()
        for parent, child in frames:
            t = TransformStamped(child_frame_id=child)
            t.header.frame_id = parent
            msg.transforms.append(t)
        slots = {}
        for k in range(len(frames)):
            tf = f"transforms.{k}"
            slots[f"stamp{k}"] = ((f"{tf}.header.stamp.sec", f"{tf}.header.stamp.nanosec"), "i4")
            slots[f"xyz{k}"] = (tuple(f"{tf}.transform.translation.{c}" for c in "xyz"), "f8")
            slots[f"xyzw{k}"] = (tuple(f"{tf}.transform.rotation.{c}" for c in "xyzw"), "f8")
        self.n = len(frames)
        self._tpl = SerializedTemplate(msg, slots)
        self._stamps = self._tpl.group([f"stamp{k}" for k in range(self.n)])
        self.translations = self._tpl.group([f"xyz{k}" for k in range(self.n)])  # [n, 3]
        self.rotations = self._tpl.group([f"xyzw{k}" for k in range(self.n)])    # [n, 4] x, y, z, w
        self.rotations[...] = (0.0, 0.0, 0.0, 1.0)

    def set_stamp(self, t: float | Time) -> None:
        st = t if isinstance(t, Time) else stamp(t)
        self._stamps[...] = (st.sec, st.nanosec)

    def translation(self, k: int) -> np.ndarray:
        """Writable view of transform ``k``'s translation (x, y, z)."""
        return self._tpl._views[f"xyz{k}"]

    def serialized(self) -> bytes:
        return self._tpl.serialized()


_XYZ_VOID = np.dtype((np.void, 12))
_CLOUD_WRITE = np.dtype({"names": ["xyz", "ring"], "formats": [_XYZ_VOID, "<u2"], "offsets": [0, 12],
                         "itemsize": CLOUD_DTYPE.itemsize})  # CLOUD_DTYPE's bytes; _pad stays zero


class CloudSerializer:
    """The bridge's PointCloud2 (the layout of ``make_cloud``) serialised straight from the scan.

    The message is a fixed prefix, the data's length and bytes, and a fixed suffix; the prefix and
    suffix are cut from two serialisations of the same cloud with different data, and checked."""

    def __init__(self, frame: str) -> None:
        w = CLOUD_DTYPE.itemsize
        empty = make_cloud(np.zeros((0, 3), np.float32), np.zeros(0, np.uint16), frame, 0.0)
        one = make_cloud(np.full((1, 3), 1.5, np.float32), np.full(1, 7, np.uint16), frame, 0.0)
        s0, s1 = serialize_message(empty), serialize_message(one)
        data = bytes(one.data)
        # s0 = prefix + u32 0 + suffix; s1 = the prefix (width, row_step changed) + u32 w + data + suffix
        at = next((k for k in range(len(s0) - 4, -1, -1)
                   if s0[k:k + 4] == bytes(4) and s1[k:k + 4] == w.to_bytes(4, "little")
                   and s1[k + 4:k + 4 + w] == data and s1[k + 4 + w:] == s0[k + 4:]), None)
        if at is None:
            raise RuntimeError("could not find the PointCloud2 data field in its serialisation")
        self._tpl = SerializedTemplate(empty, {"stamp": (("header.stamp.sec", "header.stamp.nanosec"), "i4"),
                                               "width": (("width",), "u4"), "row_step": (("row_step",), "u4")})
        self._at, self._suffix = at, bytes(s0[at + 4:])
        self._buf = bytearray()

    def serialize(self, points: np.ndarray, rings: np.ndarray, t: float) -> bytes:
        n, w = len(points), CLOUD_DTYPE.itemsize
        tpl = self._tpl
        tpl.set_stamp(t)
        tpl["width"], tpl["row_step"] = n, n * w
        total = self._at + 4 + n * w + len(self._suffix)
        if len(self._buf) < total:
            self._buf = bytearray(total + 64 * w)  # zeroed: the pad bytes stay zero for good
        buf = self._buf
        buf[: self._at] = memoryview(tpl._buf)[: self._at]
        buf[self._at : self._at + 4] = (n * w).to_bytes(4, "little")
        off = self._at + 4
        if n:  # xyz as one 12-byte item a point: numpy's inner loop runs over points, not over 3
            rec = np.frombuffer(buf, _CLOUD_WRITE, n, off)
            rec["xyz"] = np.ascontiguousarray(points, np.float32).view(_XYZ_VOID)[:, 0]
            rec["ring"] = rings
        buf[off + n * w : total] = self._suffix
        return bytes(memoryview(buf)[:total])
