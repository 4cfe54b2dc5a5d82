"""Policy node: joint states, odometry, perception and a goal in; joint targets by name out.

A thin ROS shell over ``policy_core.PolicyCore``: it converts messages, pairs each joint state with
the odometry of its own time (``stamp_sync``) and, in goal control, with the foot scan of that
joint state, ticks the core once per joint state (50 Hz from the bridge), and publishes.

  sub  /joint_states (sensor_msgs/JointState)            by name, any order
       /odom (nav_msgs/Odometry)                          odom -> base, twist in base (REP-105)
       /perception/foot_scan, /perception/sparse_lidar    goal control
       /goal_pose (geometry_msgs/PoseStamped)             frame odom or base (RViz's goal tool)
       /cmd_vel (geometry_msgs/Twist)                     motion control
       /policy/motion (std_msgs/String)                   motion control: a library motion by name
  pub  /joint_targets (sensor_msgs/JointState)            name + position
       /policy/state (anymal_prior_msgs/PolicyState)      every tick
       /policy/markers (visualization_msgs/MarkerArray)   goal and path walked, every marker_every-th tick
"""

from __future__ import annotations

import collections
import os
import pathlib
import sys
import time

import numpy as np
from anymal_prior_msgs.msg import FootHeightScan, PolicyState, SparseLidarScan
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from anymal_prior_sim import robot as R
from anymal_prior_sim.node_utils import ConfigError, ThrottledLog, WatchedInputs, declare_validated, spin_node
from anymal_prior_sim.params import Spec
from anymal_prior_sim.ros_msgs import stamp, to_seconds

from . import markers
from .foot_scan import RingPattern
from .manifest import ManifestError
from .policy_core import CoreParams, Extero, Joints, Mode, Odom, PolicyCore, TickResult
from .runtime import LowLevel, Student
from .sparse_lidar import SparseCone
from .stamp_sync import References

NODE_NAME = "anymal_prior_policy"
SCHEMA: dict[str, Spec] = {
    "lowlevel_path": Spec(str), "student_path": Spec(str), "control": Spec(str, choices=("motion", "goal")),
    "motion": Spec(str), "max_age_s": Spec(float, 0.001, 10.0), "max_latency_s": Spec(float, 0.0, 10.0),
    "watchdog_s": Spec(float, 0.01, 60.0), "input_silence_s": Spec(float, 0.0, 600.0),
    "reach_distance": Spec(float, 0.01, 10.0), "reach_dwell_s": Spec(float, 0.0, 60.0),
    "max_goal_distance": Spec(float, 0.1, 1000.0), "velocity_command": Spec(float, 0.0, 5.0),
    "cmd_vel_timeout_s": Spec(float, 0.0, 60.0), "odom_frame": Spec(str), "base_frame": Spec(str),
    "inference_threads": Spec(int, 1, 64), "pair_timeout_s": Spec(float, 0.0, 10.0),
    "goal_max_speed": Spec(float, 0.0, 5.0), "goal_turn_speed": Spec(float, 0.0, 5.0),
    "publish_markers": Spec(bool), "marker_every": Spec(int, 1, 1000),
    "stop_damping": Spec(float, 0.0, 6.0),
}
PATH_POINTS = 2000  # the path marker keeps this many points (5 cm apart: the last 100 m)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
MAX_PENDING = 20
CONTROL_DT = R.Timing().control_dt
# the sensor inputs (with /clock under use_sim_time): what a relay between the nodes remaps
# (tests/benchmarks/fault_harness.py)
JOINT_STATES, ODOM, FOOT_SCAN, SPARSE_LIDAR = "/joint_states", "/odom", "/perception/foot_scan", "/perception/sparse_lidar"
SENSOR_INPUTS = (JOINT_STATES, ODOM, FOOT_SCAN, SPARSE_LIDAR)


def default_lowlevel_path() -> str:
    """$ANYMAL_PRIOR_ARTIFACTS/lowlevel where that is set, else the export installed with this
    package (share/anymal_prior_policy/artifacts/lowlevel, from training/artifacts at build time)."""
    root = os.environ.get("ANYMAL_PRIOR_ARTIFACTS", "")
    if root:
        return str(pathlib.Path(root) / "lowlevel")
    from ament_index_python.packages import get_package_share_directory

    installed = pathlib.Path(get_package_share_directory("anymal_prior_policy")) / "artifacts" / "lowlevel"
    if not (installed / "manifest.json").is_file():
        raise ConfigError("parameter 'lowlevel_path': expected the folder of a low-level export (none is "
                          f"installed at {installed}, and ANYMAL_PRIOR_ARTIFACTS is not set), got ''")
    return str(installed)


class PolicyNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.p = p = declare_validated(self, "anymal_prior_policy", "policy.yaml", SCHEMA)
        self.warn = ThrottledLog(self)
        ll_path = p["lowlevel_path"] or default_lowlevel_path()
        self.lowlevel = LowLevel(ll_path, p["inference_threads"])
        self.scan_points, self.cone_bins = 4 * RingPattern().points_per_foot, SparseCone().size
        student = Student(p["student_path"], self.lowlevel, self.scan_points, self.cone_bins, p["inference_threads"]) \
            if p["student_path"] else None
        params = CoreParams(control=p["control"], max_age_s=p["max_age_s"], max_latency_s=p["max_latency_s"],
                            reach_distance=p["reach_distance"],
                            reach_dwell_s=p["reach_dwell_s"], max_goal_distance=p["max_goal_distance"],
                            velocity_command=p["velocity_command"], cmd_vel_timeout_s=p["cmd_vel_timeout_s"],
                            goal_max_speed=p["goal_max_speed"], goal_turn_speed=p["goal_turn_speed"],
                            stop_damping=p["stop_damping"])
        try:
            self.core = PolicyCore(self.lowlevel, params, student)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        if p["motion"]:
            problem = self.core.set_motion(p["motion"])
            if problem:
                raise ConfigError(f"parameter 'motion': {problem}")
        self.odoms: References[Odom] = References(20)
        self.scans: References[Extero] = References(10)
        self.sparse: Extero | None = None
        self.pending: list[tuple[float, Joints | str, float]] = []  # (stamp, joints, arrival [steady s])
        self.last_js_stamp = float("-inf")
        self.command_count = 0
        self.last_tick_stamp, self.before_last_tick = float("nan"), None
        self.pub_targets = self.create_publisher(JointState, "/joint_targets", RELIABLE)
        self.pub_state = self.create_publisher(PolicyState, "/policy/state", RELIABLE)
        self.pub_markers = self.create_publisher(MarkerArray, "/policy/markers", QoSProfile(depth=1)) \
            if p["publish_markers"] else None
        self.path: collections.deque = collections.deque(maxlen=PATH_POINTS)  # base positions walked, odom
        self.ticks = 0
        self.inputs = WatchedInputs(self, p["input_silence_s"], self.warn)  # the sensor inputs
        self.inputs.create(JointState, JOINT_STATES, self._on_joints, RELIABLE)
        self.inputs.create(Odometry, ODOM, self._on_odom, RELIABLE)
        self.inputs.create(FootHeightScan, FOOT_SCAN, self._on_scan, RELIABLE)
        self.inputs.create(SparseLidarScan, SPARSE_LIDAR, self._on_sparse, RELIABLE)
        self.create_subscription(PoseStamped, "/goal_pose", self._on_goal, RELIABLE)
        self.create_subscription(Twist, "/cmd_vel", self._on_cmd_vel, RELIABLE)
        self.create_subscription(String, "/policy/motion", self._on_motion, RELIABLE)
        self.last_joint_time = self.get_clock().now()
        self.last_joint_steady = time.monotonic()
        self.create_timer(p["watchdog_s"] / 2, self._watchdog)
        # pairing waits are bounded in steady (wall) time, also under sim time: an input that never
        # comes (odometry lost) must not hold the joint state, and so the answer, back for long
        self.create_timer(0.005, self._flush, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"{p['control']} control; prior {ll_path} ({len(self.lowlevel.motions)} motions)"
            + (f"; student {p['student_path']}" if student else "; no student"))

    # --- inputs -------------------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        t = to_seconds(msg.header.stamp)
        self.last_joint_time = self.get_clock().now()
        self.last_joint_steady = time.monotonic()
        if t < self.last_js_stamp - 1e-9:
            self.warn("warning", f"/joint_states stamp {t:.3f} older than the previous one ({self.last_js_stamp:.3f}): dropped")
            return
        self.last_js_stamp = t  # equal stamps pass: a bridge reset republishes its state
        try:
            q = R.reorder(np.asarray(msg.position, dtype=np.float64), msg.name)
            qd = R.reorder(np.asarray(msg.velocity, dtype=np.float64), msg.name)
            item: Joints | str = Joints(t, q, qd)
        except ValueError as e:
            item = f"joint states unusable: {e}"
        self.pending.append((t, item, time.monotonic()))
        self._flush()

    def _on_odom(self, msg: Odometry) -> None:
        if msg.header.frame_id != self.p["odom_frame"] or msg.child_frame_id != self.p["base_frame"]:
            self.warn("warning", f"ignoring /odom in frame '{msg.header.frame_id}' -> '{msg.child_frame_id}', "
                                 f"expected '{self.p['odom_frame']}' -> '{self.p['base_frame']}'")
            return
        p, q, v, w = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear, msg.twist.twist.angular
        quat = np.array([q.w, q.x, q.y, q.z])
        n = np.linalg.norm(quat)
        self.odoms.add(to_seconds(msg.header.stamp), Odom(to_seconds(msg.header.stamp), np.array([p.x, p.y, p.z]),
                                                         quat / n if n > 0 else quat * np.nan,
                                                         np.array([v.x, v.y, v.z]), np.array([w.x, w.y, w.z])))
        self._flush()

    @staticmethod
    def _extero(msg, values, size: int, what: str) -> Extero:
        """A perception message as the core's input; a wrong size makes it invalid, never reshaped."""
        v = np.asarray(values, dtype=np.float64)
        t = to_seconds(msg.header.stamp)
        if v.size != size:
            return Extero(t, np.zeros(size), False, f"{v.size} {what}, expected {size}")
        return Extero(t, v, bool(msg.valid), msg.status)

    def _on_scan(self, msg: FootHeightScan) -> None:
        e = self._extero(msg, msg.heights, self.scan_points, "heights")
        self.scans.add(e.stamp, e)
        self._flush()

    def _on_sparse(self, msg: SparseLidarScan) -> None:
        self.sparse = self._extero(msg, msg.ranges, self.cone_bins, "ranges")
        self._flush()

    def _on_goal(self, msg: PoseStamped) -> None:
        self.command_count += 1
        xy = np.array([msg.pose.position.x, msg.pose.position.y], dtype=np.float64)
        near = self.odoms.nearest(self.odoms.newest)
        odom = near[1] if near else None
        frame = msg.header.frame_id
        if frame == self.p["base_frame"]:
            if odom is None:
                self.get_logger().warning("goal in the base frame refused: no odometry yet to place it")
                return
            yaw = float(R.yaw_from_quat_wxyz(odom.quat_wxyz))
            c, s = np.cos(yaw), np.sin(yaw)
            xy = odom.position[:2] + np.array([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])
        elif frame != self.p["odom_frame"]:
            self.get_logger().warning(f"goal refused: frame '{frame}' is neither '{self.p['odom_frame']}' nor "
                                      f"'{self.p['base_frame']}' (there is no /tf here)")
            return
        problem = self.core.set_goal(xy, odom)
        if problem:
            self.get_logger().warning(problem + "; the current goal stays")
        else:
            self.get_logger().info(f"goal ({xy[0]:.2f}, {xy[1]:.2f}) in {self.p['odom_frame']}")

    def _on_cmd_vel(self, msg: Twist) -> None:
        self.command_count += 1
        # counted from the next tick's joint-state stamp (the core's time base): sim or wall time
        # alike, and a replay of a bag applies it at the same tick
        problem = self.core.set_cmd_vel(None, np.array([msg.linear.x, msg.linear.y, msg.angular.z]))
        if problem:
            self.warn("warning", problem)

    def _on_motion(self, msg: String) -> None:
        self.command_count += 1
        problem = self.core.set_motion(msg.data)
        if problem:
            self.get_logger().warning(problem)

    # --- ticks --------------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _flush(self) -> None:
        """Tick for every joint state whose odometry (and, for an active goal in goal control, foot
        scan) of its own time has arrived; one that waited pair_timeout_s (steady time) goes with what
        there is and the core's checks decide; one that a newer joint state is max_age_s ahead of,
        its own inputs not come, is stale: a safe stop."""
        need_scan = self.p["control"] == "goal" and self.core.goal is not None
        while self.pending:
            t, item, arrived = self.pending[0]
            # the sparse cone is stamped with its cloud (10 Hz), not the joint state: any will do
            caught_up = self.odoms.newest >= t - 1e-9 and (
                not need_scan or (self.scans.newest >= t - 1e-9 and self.sparse is not None))
            newest_js = self.pending[-1][0]
            # before any odometry at all there is no older one to go with: the state waits for its own
            # (a lock-step bridge waits with it) instead of being answered unpaired after pair_timeout_s,
            # which made a run's first answer depend on discovery timing (the /odom subscription can
            # match after /joint_states) and a lock-step recording irreproducible. A newer state
            # max_age_s ahead still releases it (realtime: the default stance is held while waiting).
            waited = self.odoms.newest > float("-inf") and time.monotonic() - arrived > self.p["pair_timeout_s"]
            # late: a joint state max_age_s newer came while its own inputs did not, and it has waited a
            # control period (steady time) for them; a backlog the executor delivers at once (the
            # node starved of CPU) holds every input right behind its joint states, not stale ones
            late = newest_js - t > self.p["max_age_s"] - 1e-6 and time.monotonic() - arrived > CONTROL_DT
            if not (caught_up or waited or late or len(self.pending) > MAX_PENDING):
                return
            self.pending.pop(0)
            if late and not caught_up and not isinstance(item, str):
                # gone with the nearest (older) input, it was answered as fresh, max_age_s late, and the
                # stop came a period after the input went stale (the fault harness: perception killed)
                missing = "odometry" if self.odoms.newest < t - 1e-9 else "perception"
                item = (f"no {missing} of its time while a joint state {newest_js - t:.2f} s newer came "
                        f"(max_age_s {self.p['max_age_s']:g})")
            self._tick(t, item)

    def _tick(self, t: float, item: Joints | str) -> None:
        if t == self.last_tick_stamp:
            self.core.restore(self.before_last_tick)  # a republished state: answer it afresh
        else:
            self.before_last_tick, self.last_tick_stamp = self.core.snapshot(), t
        if isinstance(item, str):
            result = self.core.force_stop(item)
        else:
            near = self.odoms.nearest(t)
            scan = self.scans.nearest(t)
            # the latency check on the newest joint state only: one with newer ones behind it is a
            # backlog the next answer overtakes (a stall of this node), not the robot's input arriving late
            now = self._latency_clock() if t >= self.last_js_stamp - 1e-9 else None
            result = self.core.tick(item, near[1] if near else None, scan[1] if scan else None, self.sparse, now)
        if result.mode == Mode.SAFE_STOP:
            self.warn("warning", f"safe stop: {result.status}")
        self._publish(t, result)

    def _latency_clock(self) -> float | None:
        """The clock joint-state stamps are compared with (max_latency_s): the bridge's /clock under
        use_sim_time, once one came; otherwise none (stamps on wall time may come from anywhere)."""
        if not self.get_clock().ros_time_is_active:
            return None
        now = self._now()
        return now if now > 0.0 else None

    def _watchdog(self) -> None:
        age = (self.get_clock().now() - self.last_joint_time).nanoseconds * 1e-9
        # silent on the node's clock and in steady time: a /clock that stopped and came back jumps
        # the node's clock while joint states kept coming (the fault harness: a stop every time)
        if age > self.p["watchdog_s"] and time.monotonic() - self.last_joint_steady > self.p["watchdog_s"] and self.core.mode not in (Mode.SAFE_STOP, Mode.WAITING_FOR_INPUTS):
            self._publish(self._now(), self.core.force_stop(f"no joint states for {age:.2f} s"))

    def _publish(self, t: float, r: TickResult) -> None:
        js = JointState(name=list(R.JOINT_NAMES), position=[float(x) for x in r.q_target])
        js.header.stamp = stamp(t)
        self.pub_targets.publish(js)
        st = PolicyState(mode=int(r.mode), status=r.status, control=self.p["control"], motion=r.motion,
                         latent_command=[float(x) for x in r.latent_command], joint_names=list(R.JOINT_NAMES),
                         joint_residuals=[float(x) for x in r.residual], goal_distance=float(r.goal_distance),
                         command_count=self.command_count)
        st.header.stamp = stamp(t)
        self.pub_state.publish(st)
        if self.pub_markers is not None:
            self._publish_markers(st.header.stamp)

    def _publish_markers(self, st) -> None:
        near = self.odoms.nearest(self.odoms.newest)
        if near is not None and np.isfinite(near[1].position).all():
            pos = near[1].position
            if not self.path or np.linalg.norm(pos - self.path[-1]) > 0.05:
                self.path.append(pos.copy())
        self.ticks += 1
        if (self.ticks - 1) % self.p["marker_every"]:
            return
        frame = self.p["odom_frame"]
        ground = (self.path[-1][2] - R.DEFAULT_BASE_HEIGHT) if self.path else 0.0
        out = MarkerArray(markers=markers.goal(self.core.goal, ground, self.p["reach_distance"], frame, st))
        out.markers.append(markers.path(np.array(self.path).reshape(-1, 3), frame, st))
        self.pub_markers.publish(out)


def main(args: list[str] | None = None) -> int:
    return spin_node(PolicyNode, NODE_NAME, (ConfigError, ManifestError), args)


if __name__ == "__main__":
    sys.exit(main())
