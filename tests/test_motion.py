"""Motion data: IK, retargeting, the synthetic gait library, the dataset format and importers."""

import io
import json
import tarfile

import numpy as np
import pytest

from anymal_prior_sim import robot as R
from anymal_prior_training.motion import clip as C
from anymal_prior_training.motion import gaits
from anymal_prior_training.motion.fetch import extract_motions
from anymal_prior_training.motion.ik import solve, solve_sequence
from anymal_prior_training.motion.importers import (BvhMarkerNames, bvh_positions, load_bvh, load_peng_json,
                                                    read_bvh, read_peng_markers)
from anymal_prior_training.motion.retarget import MarkerMap, retarget_markers, robot_hips_base

FLOOR = R.FOOT_RADIUS - R.FOOT_SPHERE_ABOVE_FOOT


@pytest.fixture(scope="module")
def trot():
    return gaits.generate("trot", 1.0, seconds=2.0)


def test_ik_recovers_fk_made_angles_within_limits():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, 60)
    q_true = R.DEFAULT_Q + 0.25 * np.sin(t[:, None] + rng.uniform(0, 6, 12))
    q_true = np.clip(q_true, R.LOWER_Q, R.UPPER_Q)
    q, err = solve_sequence(R.foot_positions_base(q_true))
    assert err.max() < 0.01 and err.max() < 1e-5  # 1 cm is the requirement; it converges far below
    np.testing.assert_allclose(q, q_true, atol=1e-3)
    assert np.all(q >= R.LOWER_Q) and np.all(q <= R.UPPER_Q)


def test_ik_never_violates_joint_limits():
    q_far = R.DEFAULT_Q.copy()
    q_far[0] = 1.2  # LF_HAA beyond its 0.611 rad limit
    target = R.foot_positions_base(q_far)
    q, err = solve(target, R.DEFAULT_Q)
    assert np.all(q >= R.LOWER_Q) and np.all(q <= R.UPPER_Q)
    assert err[0] > 0.01  # unreachable within the limits, and reported so
    np.testing.assert_allclose(err, np.linalg.norm(target - R.foot_positions_base(q), axis=1))


def test_retargeting_markers_made_from_the_robot_itself(trot):
    """Markers at the robot's own hips and feet: retargeting must give the robot's angles back."""
    rot = R.quat_wxyz_to_matrix(trot.base_quat)
    hips = trot.base_pos[:, None] + np.einsum("tij,fj->tfi", rot, robot_hips_base())
    pelvis = trot.base_pos - 0.3 * rot[:, :, 0]
    neck = trot.base_pos + 0.3 * rot[:, :, 0]
    markers = np.concatenate([pelvis[:, None], neck[:, None], hips, trot.foot_pos], 1)
    mm = MarkerMap(0, 1, {leg: 2 + i for i, leg in enumerate(R.LEG_NAMES)}, {leg: 6 + i for i, leg in enumerate(R.LEG_NAMES)})
    out = retarget_markers(markers, np.arange(trot.num_frames) / 50.0, mm, "self", "trot", "test", scale=1.0)
    assert out.extra["ik_error_max"] < 0.01
    np.testing.assert_allclose(out.joint_pos, trot.joint_pos, atol=2e-3)
    np.testing.assert_allclose(out.foot_pos, trot.foot_pos, atol=0.01)
    assert np.all(out.joint_pos >= R.LOWER_Q) and np.all(out.joint_pos <= R.UPPER_Q)


@pytest.mark.parametrize("gait, together", [("pace", [("LF", "LH"), ("RF", "RH")]), ("trot", [("LF", "RH"), ("RF", "LH")])])
def test_gait_library_footfalls(gait, together):
    c = gaits.generate(gait, 1.0, seconds=3.0)
    contact = c.foot_pos[:, :, 2] < FLOOR + 1e-6
    duty = contact.mean(0)
    np.testing.assert_allclose(duty, gaits.DOG_GAITS[gait].duty, atol=0.03)
    idx = {leg: i for i, leg in enumerate(R.LEG_NAMES)}
    for a, b in together:
        assert (contact[:, idx[a]] == contact[:, idx[b]]).mean() > 0.95
    assert c.synthetic and "synthetic" in c.name and "synthetic" in c.source
    assert abs(c.base_lin_vel[:, 0].mean() - c.extra["speed"]) < 0.01


def test_walk_is_a_four_beat_gait():
    c = gaits.generate("walk", 1.0, seconds=3.0)
    contact = c.foot_pos[:, :, 2] < FLOOR + 1e-6
    touchdown = [np.flatnonzero(np.diff(contact[:, i].astype(int)) == 1) for i in range(4)]
    firsts = sorted((td[0], R.LEG_NAMES[i]) for i, td in enumerate(touchdown))
    assert len({f for f, _ in firsts}) == 4  # four separate beats
    assert contact.sum(1).min() >= 2  # never fewer than two feet down


def test_dataset_round_trip_and_mapping_by_name(tmp_path, trot):
    path = C.save(trot, tmp_path / "trot.npz")
    back = C.load(path)
    np.testing.assert_array_equal(back.joint_pos, trot.joint_pos)
    assert back.state().shape == (trot.num_frames, 21) and len(C.STATE_CHANNELS) == 21
    # a file written by a tool with Isaac Lab's joint order maps back by name
    data = dict(np.load(path))
    meta = json.loads(str(data["meta"]))
    meta["joint_names"] = list(R.ISAAC_LAB_JOINT_NAMES)
    data["meta"] = json.dumps(meta)
    for k in ("joint_pos", "joint_vel"):
        data[k] = R.reorder(data[k], R.JOINT_NAMES, R.ISAAC_LAB_JOINT_NAMES)
    np.savez(tmp_path / "lab.npz", **data)
    np.testing.assert_allclose(C.load(tmp_path / "lab.npz").joint_pos, trot.joint_pos)


def _corrupt(tmp_path, trot, **changes):
    data = dict(np.load(C.save(trot, tmp_path / "x.npz")))
    meta = json.loads(str(data["meta"]))
    for k, v in changes.items():
        if k in meta:
            meta[k] = v
        else:
            data[k] = v
    data["meta"] = json.dumps(meta)
    np.savez(tmp_path / "bad.npz", **data)
    return tmp_path / "bad.npz"


@pytest.mark.parametrize("change, match", [
    ({"joint_pos": np.zeros((5, 12))}, r"'base_pos' has shape \(\d+, 3\), expected \(5, 3\)"),
    ({"joint_names": ["LF_HAA"] * 12}, "duplicate joint names"),
    ({"joint_names": [n.replace("RH_KFE", "RH_KNEE") for n in R.JOINT_NAMES]}, "unknown"),
    ({"fps": 60.0}, "60.0 fps"),
])
def test_corrupt_clip_files_are_refused_by_name(tmp_path, trot, change, match):
    with pytest.raises(C.MotionDataError, match=match) as e:
        C.load(_corrupt(tmp_path, trot, **change))
    assert "bad.npz" in str(e.value)


def test_nan_frames_are_refused(tmp_path, trot):
    q = trot.joint_pos.copy()
    q[7, 3] = np.nan
    with pytest.raises(C.MotionDataError, match=r"bad.npz: 'joint_pos' has NaN/inf in frames \[7\]"):
        C.load(_corrupt(tmp_path, trot, joint_pos=q))


def test_peng_marker_text(tmp_path):
    rng = np.random.default_rng(0)
    good = tmp_path / "dog_walk.txt"
    good.write_text("\n".join(",".join(f"{v:.4f}" for v in rng.normal(size=81)) for _ in range(5)))
    m = read_peng_markers(good)
    assert m.shape == (5, 27, 3)
    few = tmp_path / "few.txt"
    few.write_text("\n".join(",".join(["0.1"] * 60) for _ in range(3)))
    with pytest.raises(C.MotionDataError, match="few.txt: 20 markers a frame; the marker map needs 24"):
        read_peng_markers(few)
    ragged = tmp_path / "ragged.txt"
    ragged.write_text("1,2,3\n1,2,3,4,5,6\n")
    with pytest.raises(C.MotionDataError, match="ragged.txt: frames have different numbers of values"):
        read_peng_markers(ragged)
    nan = tmp_path / "nan.txt"
    nan.write_text("\n".join(",".join(["nan" if k == 1 else "0.1"] * 81) for k in range(3)))
    with pytest.raises(C.MotionDataError, match=r"nan.txt: NaN/inf in markers of frames \[1\]"):
        read_peng_markers(nan)


def test_peng_json_clip_retargets_and_bad_files_are_named(tmp_path):
    frames = []
    for k in range(40):  # a Laikago walking forward with the legs swinging
        ph = 2 * np.pi * k / 40
        legs = [v for i in range(4) for v in (0.0, 0.6 + 0.3 * np.sin(ph + np.pi * (i in (1, 2))), -1.2)]
        frames.append([0.02 * k, 0.0, 0.45, 0.0, 0.0, 0.0, 1.0, *legs])
    f = tmp_path / "dog_pace.txt"
    f.write_text(json.dumps({"LoopMode": "Wrap", "FrameDuration": 1 / 60, "Frames": frames}))
    c = load_peng_json(f, "pace", cycles=2)
    assert c.num_frames > 40 * 50 / 60 and np.isfinite(c.joint_pos).all()
    assert c.extra["ik_error_max"] < 0.02 and not c.synthetic and "peng2020" in c.source
    assert c.base_pos[-1, 0] > c.base_pos[0, 0]  # it walks forward
    bad = tmp_path / "short.txt"
    bad.write_text(json.dumps({"FrameDuration": 0.01, "Frames": [[0.0] * 18]}))
    with pytest.raises(C.MotionDataError, match=r"short.txt: frames \[0\] do not have 19 values"):
        load_peng_json(bad, "pace")
    nokey = tmp_path / "nokey.txt"
    nokey.write_text(json.dumps({"Frames": frames}))
    with pytest.raises(C.MotionDataError, match="nokey.txt: missing key 'FrameDuration'"):
        load_peng_json(nokey, "pace")


BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 10 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0166667
0 100 0 0 0 0 0 0 0
0 100 0 0 0 90 90 0 0
"""


def test_bvh_forward_kinematics(tmp_path):
    f = tmp_path / "dog.bvh"
    f.write_text(BVH)
    joints, values, dt = read_bvh(f)
    assert [j.name for j in joints] == ["Hips", "Spine", "SpineSite"] and dt == pytest.approx(1 / 60, rel=1e-4)
    p = bvh_positions(joints, values)
    np.testing.assert_allclose(p[0], [[0, 100, 0], [10, 100, 0], [10, 105, 0]], atol=1e-9)
    # frame 2: the hips turn 90 deg about y: the spine offset (10, 0, 0) goes to (0, 0, -10);
    # the spine's own 90 deg about z then turns (0, 5, 0) to (-5, 0, 0), and back through the hips to (0, 0, 5)
    np.testing.assert_allclose(p[1], [[0, 100, 0], [0, 100, -10], [0, 100, -5]], atol=1e-9)


def test_bad_bvh_files_are_named(tmp_path):
    f = tmp_path / "short.bvh"
    f.write_text(BVH.replace("0 100 0 0 0 90 90 0 0", "0 100 0 0 0 90 90 0"))
    with pytest.raises(C.MotionDataError, match=r"short.bvh: MOTION has 2 frames .* frames \[1\] do not have the 9 values"):
        read_bvh(f)
    g = tmp_path / "dog.bvh"
    g.write_text(BVH)
    with pytest.raises(C.MotionDataError, match=r"dog.bvh: joints \['Neck'"):
        load_bvh(g, "walk", BvhMarkerNames())
    h = tmp_path / "text.bvh"
    h.write_text("hello")
    with pytest.raises(C.MotionDataError, match="text.bvh: not a BVH file"):
        read_bvh(h)


def test_fetch_extracts_only_the_motion_clips(tmp_path):
    sdist = tmp_path / "motion_imitation-0.0.6.tar.gz"
    with tarfile.open(sdist, "w:gz") as tar:
        for name, text in [("motion_imitation-0.0.6/motion_imitation/data/motions/dog_pace.txt", "{}"),
                           ("motion_imitation-0.0.6/motion_imitation/robots/laikago.py", "code"),
                           ("motion_imitation-0.0.6/setup.py", "setup")]:
            data = text.encode()
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    files = extract_motions(sdist, tmp_path / "out")
    assert [f.name for f in files] == ["dog_pace.txt"]
    assert "CC BY-NC 4.0" in (tmp_path / "out" / "LICENCE_NOTICE.txt").read_text()
