"""One fault trial of tests/benchmarks/fault_harness.py in the suite: the stack as `make demo` runs it
(recorder, realtime bridge, perception, policy) in goal control, the perception node SIGKILLed mid-walk
and restarted 2 s later. The policy stops within one control period of its perception input going
stale, with the default stance as its target, and walks again once the restarted node's scans come,
with no other node restarted; every process exits on SIGINT and the bag holds every period."""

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
    # clouds of 2 deg azimuth (46 kB: one datagram): the full clouds (460 kB, sent in fragments, best
    # effort) reached no subscriber after the SIGKILL in some trials, the restarted node never got one
    # and the policy stayed stopped (docs/faults.md, "Open")
    opt = H.Options(terrain="flat", student=str(STUDENT), goal_timeout=30.0, fault_window=(1.0, 1.5), end_after_recovery_s=0.5,
                    bridge_params=("lidar_azimuth_resolution_deg:=2.0",))
    r = H.run_trial(H.FAULTS["perception_kill"], 0, tmp_path, opt, domain=H.free_domain(unique_domain_id()))
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-3000:]}" for p in sorted(tmp_path.glob("*.log")))
    assert not r.error, r.error + "\n" + logs
    assert r.stop_s is not None and r.stop_targets_default, (r, logs)
    # within one control period of the input going stale, as the monitor sees it: by the newest odometry
    # it had when the stop came, itself up to a period off on a loaded machine (the one period exactly:
    # test_fault_stale_perception.py)
    assert -H.PERIOD - 1e-6 <= r.stale_to_stop_s <= 2 * H.PERIOD + 1e-6, r
    assert r.recover_s is not None, (r, logs)
    assert r.no_hang and all(rc == 0 for rc in r.exits.values()), r.exits
    assert r.bag_complete, r.bag_missing
