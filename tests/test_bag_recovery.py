"""Bags that survive a crash (reindex_bag, the recorder's flush bound) and bad bags refused by name."""

from __future__ import annotations

import pathlib
import re
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from sensor_msgs.msg import JointState

from anymal_prior_sim import robot as R
from anymal_prior_sim.bag_io import BagError, bag_messages, bag_qos, flush, open_bag, typestore_for
from anymal_prior_sim.bag_repair import BagRepairError, reindex
from anymal_prior_policy.replay import read_bag
from ros_helpers import Probe, Process, ros2_run_path, ros_env, unique_domain_id

JS = "sensor_msgs/msg/JointState"
STORE = typestore_for([JS, "anymal_prior_msgs/msg/PolicyState"])


def _js(i: int) -> bytes:
    t = STORE.types
    msg = t[JS](t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](i, 0), "base"), ["a"],
                np.array([float(i)]), np.zeros(1), np.zeros(1))
    return STORE.serialize_cdr(msg, JS)


def _write(bag: pathlib.Path, storage: str, n: int, crash_after: int | None = None) -> pathlib.Path | None:
    """Write n messages; with crash_after, copy the folder as a crash would leave it right after
    flushing message crash_after - 1, and return the copy."""
    w = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3)
    w.open()
    conn = w.add_connection("/joint_states", JS, typestore=STORE, offered_qos_profiles=[bag_qos(True)])
    w.add_connection("/policy/state", "anymal_prior_msgs/msg/PolicyState", typestore=STORE)
    crashed = None
    for i in range(n):
        w.write(conn, 1_000_000 * (i + 1), _js(i))
        if crash_after is not None and i == crash_after - 1:
            flush(w)
            crashed = bag.with_name(bag.name + "_crashed")
            shutil.copytree(bag, crashed)
    w.close()
    return crashed


def _secs(bag: pathlib.Path) -> list[int]:
    with Reader(bag) as r:
        return [STORE.deserialize_cdr(d, c.msgtype).header.stamp.sec for c, _, d in r.messages()]


def _mcap_secs(bag: pathlib.Path) -> list[int]:
    """Read with the mcap package's indexed reader (it needs the summary a crash leaves out)."""
    [f] = bag.glob("*.mcap")
    with f.open("rb") as fh:
        reader = make_reader(fh)
        assert reader.get_summary() is not None
        return [STORE.deserialize_cdr(m.data, JS).header.stamp.sec for _, _, m in reader.iter_messages()]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_reindex_recovers_every_flushed_message(tmp_path, storage):
    crashed = _write(tmp_path / "run", storage, 300, crash_after=200)
    with pytest.raises(BagError, match="no metadata.yaml.*reindex_bag"):
        open_bag(crashed)
    found = reindex(crashed)
    assert found.counts() == {"/joint_states": 200, "/policy/state": 0}
    assert _secs(crashed) == list(range(200))
    with Reader(crashed) as r:  # topics, types, QoS and type hashes as the intact recording has them
        with Reader(tmp_path / "run") as ref:
            assert [(c.topic, c.msgtype, c.digest) for c in r.connections] == \
                   [(c.topic, c.msgtype, c.digest) for c in ref.connections]
            assert r.connections[0].ext.offered_qos_profiles == ref.connections[0].ext.offered_qos_profiles
    if storage == "mcap":
        assert _mcap_secs(crashed) == list(range(200))
    assert any(p.name.endswith(".crashed") for p in crashed.iterdir())  # the original is kept


def test_reindex_drops_only_the_cut_record(tmp_path):
    crashed = _write(tmp_path / "run", "mcap", 300, crash_after=150)
    [f] = crashed.glob("*.mcap")
    with f.open("ab") as fh:  # a chunk the kill cut short: header says 5000 bytes, 3 arrived
        fh.write(b"\x06" + (5000).to_bytes(8, "little") + b"abc")
    found = reindex(crashed)
    assert found.dropped_bytes == 12 and _secs(crashed) == list(range(150))


def test_reindex_refuses_what_it_cannot_recover(tmp_path):
    _write(tmp_path / "intact", "mcap", 10)
    with pytest.raises(BagRepairError, match="has a metadata.yaml already"):
        reindex(tmp_path / "intact")
    (tmp_path / "garbage").mkdir()
    (tmp_path / "garbage" / "garbage.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagRepairError, match="not an mcap file"):
        reindex(tmp_path / "garbage")
    assert (tmp_path / "garbage" / "garbage.mcap").exists()  # left as it was
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagRepairError, match="no .mcap or .db3"):
        reindex(tmp_path / "empty")


def _bad_bags(root: pathlib.Path) -> dict[str, tuple[pathlib.Path, str]]:
    """name -> (bag, the words the refusal must contain)."""
    _write(root / "good", "mcap", 20)
    out = {"missing": (root / "nope", "no such bag")}
    [f] = (root / "good").glob("*.mcap")
    out["file_not_dir"] = (f, "a bag is a directory")

    def variant(name: str) -> pathlib.Path:
        d = root / name
        shutil.copytree(root / "good", d)
        return d

    d = variant("no_meta")
    (d / "metadata.yaml").unlink()
    out["no_metadata"] = (d, "no metadata.yaml")
    d = variant("bad_yaml")
    (d / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed")
    out["bad_metadata"] = (d, "not rosbag2 metadata")
    d = variant("wrong_storage")
    meta = (d / "metadata.yaml").read_text()
    (d / "metadata.yaml").write_text(meta.replace("storage_identifier: mcap", "storage_identifier: sqlite3"))
    out["storage_mismatch"] = (d, "says storage 'sqlite3', the file is mcap")
    d = variant("unknown_storage")
    (d / "metadata.yaml").write_text(meta.replace("storage_identifier: mcap", "storage_identifier: hdf5"))
    out["unknown_storage"] = (d, "storage_identifier 'hdf5'")
    d = variant("missing_file")
    next(d.glob("*.mcap")).unlink()
    out["listed_file_missing"] = (d, "which is not in the bag")
    d = variant("truncated")
    g = next(d.glob("*.mcap"))
    g.write_bytes(g.read_bytes()[: g.stat().st_size // 2])
    out["truncated"] = (d, "cannot be read|damaged storage")
    d = variant("garbage")
    next(d.glob("*.mcap")).write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 4)
    out["garbage"] = (d, "cannot be read|damaged storage")
    d = variant("unknown_type")
    (d / "metadata.yaml").write_text(meta.replace("anymal_prior_msgs/msg/PolicyState", "nobody_msgs/msg/Thing"))
    out["unknown_type"] = (d, "unknown message type|cannot be read")
    return out


def test_bad_bags_are_refused_by_name(tmp_path):
    for name, (bag, words) in _bad_bags(tmp_path).items():
        with pytest.raises(BagError, match=words) as err:
            r = open_bag(bag)
            list(bag_messages(r, r.connections, bag))  # damage that only shows while reading
        assert str(bag.name) in str(err.value), name
        with pytest.raises(BagError, match=words):
            read_bag(str(bag))  # the replay tool


def test_play_bag_refuses_a_bad_bag_with_its_reason(tmp_path):
    bags = _bad_bags(tmp_path)
    for name in ("no_metadata", "storage_mismatch", "truncated"):
        bag, words = bags[name]
        p = subprocess.run([ros2_run_path("anymal_prior_sim", "play_bag"), str(bag)], env=ros_env(unique_domain_id()),
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 1, (name, p.stdout, p.stderr)
        assert "Traceback" not in p.stderr, p.stderr
        assert re.search(words, p.stderr + p.stdout), (name, p.stderr)


def test_sigkill_loses_at_most_the_flush_interval(tmp_path):
    """The recorder killed outright mid-run: after reindex_bag every message published more than one
    flush interval (0.5 s) before the kill is in the bag, read by rosbags and by the mcap package."""
    domain = unique_domain_id()
    bag = tmp_path / "killed"
    probe = Probe(domain)
    sent: list[tuple[float, int]] = []
    try:
        pub = probe.node.create_publisher(JointState, "/joint_states", 1000)
        rec = Process("anymal_prior_sim", "record_bag", [str(bag), "--topics", "/joint_states", "--flush-interval", "0.5"],
                      domain)
        probe.spin_until(lambda: pub.get_subscription_count() > 0, 30.0, "the recorder's subscription")
        t_end = time.monotonic() + 3.0
        i = 0
        while time.monotonic() < t_end:
            msg = JointState(name=list(R.JOINT_NAMES), position=[float(i)] * 12)
            msg.header.stamp.sec = i
            pub.publish(msg)
            sent.append((time.monotonic(), i))
            i += 1
            probe.spin_for(0.01)
        rec.proc.send_signal(signal.SIGKILL)
        t_kill = time.monotonic()
        rec.wait(10)
    finally:
        probe.close()
    assert not (bag / "metadata.yaml").exists()
    p = subprocess.run([ros2_run_path("anymal_prior_sim", "reindex_bag"), str(bag)], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "/joint_states:" in p.stdout and "recovered" in p.stdout
    got = _secs(bag)
    must = [k for t, k in sent if t < t_kill - 0.5 - 0.1]  # the bound, plus the recorder's 20 ms poll
    assert len(must) > 100
    assert got[: len(must)] == must, (len(got), len(must))
    assert got == list(range(len(got)))  # nothing out of order or duplicated
    assert _mcap_secs(bag) == got
