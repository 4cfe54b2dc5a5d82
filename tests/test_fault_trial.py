"""One fault trial of tests/benchmarks/fault_harness.py in the suite: the stack as `make demo` runs it
(recorder, realtime bridge with full-size LiDAR clouds, perception, policy; the shipped DDS profile)
in goal control, the perception node SIGKILLed mid-walk and restarted 2 s later. The policy stops
within one control period of its perception input going stale, with the default stance as its
target, and walks again within seconds of the restarted node's first scan, with no other node
restarted; the clouds keep reaching the recorder; every process exits on SIGINT and the bag holds
every period. On Fast DDS's default 512 KiB shared-memory segment (``--transports localhost``) the
clouds stopped reaching the subscribers after the kill in 2 of 3 harness trials, and this trial kept
0.54-0.79 of them in 4 of 5 runs (docs/faults.md)."""

import pathlib
import sys

import pytest

from ros_helpers import unique_domain_id

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / "benchmarks"))
import fault_harness as H  # noqa: E402

STUDENT = pathlib.Path(__file__).resolve().parents[1] / "training" / "artifacts" / "student_wip"


@pytest.mark.skipif(not (STUDENT / "manifest.json").is_file(), reason=f"no student export at {STUDENT}")
def test_perception_killed_and_restarted_gives_a_safe_stop_then_recovery(tmp_path):
    # the trial ends 0.5 s after the policy walks again; the untrained-for-flat student may fall on
    # its own, which this test does not judge (the harness's table reports it)
    opt = H.Options(terrain="flat", student=str(STUDENT), goal_timeout=30.0, fault_window=(1.0, 1.5), end_after_recovery_s=0.5)
    r = H.run_trial(H.FAULTS["perception_kill"], 0, tmp_path, opt, domain=H.free_domain(unique_domain_id()))
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-3000:]}" for p in sorted(tmp_path.glob("*.log")))
    assert not r.error, r.error + "\n" + logs
    assert r.stop_s is not None and r.stop_targets_default, (r, logs)
    # within one control period of the input going stale, as the monitor sees it: by the newest odometry
    # it had when the stop came, itself up to a period off on a loaded machine (the one period exactly:
    # test_fault_stale_perception.py)
    assert -H.PERIOD - 1e-6 <= r.stale_to_stop_s <= 2 * H.PERIOD + 1e-6, r
    # walking 0-0.44 s after the restarted node's first scan in the harness's trials; 26-35 s, or never,
    # when the clouds had stopped
    assert r.recover_s is not None and r.recover_s <= 5.0, (r, logs)
    # every cloud after the kill in the bag in the harness's trials and in this one (best effort: a few
    # may go on a loaded machine); 0.54-0.79 in 4 of 5 runs of this trial on the 512 KiB segment
    assert r.clouds_after_fault is not None and r.clouds_after_fault >= 0.9, (r, logs)
    assert r.no_hang and all(rc == 0 for rc in r.exits.values()), r.exits
    assert r.bag_complete, r.bag_missing
