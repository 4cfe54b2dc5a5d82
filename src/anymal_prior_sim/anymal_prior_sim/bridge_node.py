"""ROS 2 shell of the MuJoCo simulation: publishes sensors, takes joint targets by name.

Topics (frames per REP-105: odom -> base; stamps are simulation time, also published on /clock):
  pub /clock (rosgraph_msgs/Clock), /joint_states (sensor_msgs/JointState), /imu/data (sensor_msgs/Imu),
      /odom (nav_msgs/Odometry), /lidar/points (sensor_msgs/PointCloud2), /elevation_map
      (anymal_prior_msgs/ElevationMap), /foot_contacts (anymal_prior_msgs/FootContacts),
      /sim/body_contacts (anymal_prior_msgs/BodyContacts: base, thighs, shanks; with each state),
      /tf (tf2_msgs/TFMessage: odom -> base and every joint, with each state), /tf_static (the feet and
      the LiDAR and IMU mounts, once, transient local), /robot_description (std_msgs/String: URDF
      generated from robot.py, transient local)
  sub /joint_targets (sensor_msgs/JointState: name + position only)
  srv /sim/reset (anymal_prior_msgs/ResetRobot), /sim/set_terrain (anymal_prior_msgs/SetTerrain: name,
      difficulty, seed and optionally the tile size and obstacle count, terrain.tile_geometry)
"""

from __future__ import annotations

import signal
import sys
import threading
import time
import traceback

import numpy as np
import rclpy
from anymal_prior_msgs.msg import BodyContacts, ElevationMap, FootContacts
from anymal_prior_msgs.srv import ResetRobot, SetTerrain
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from . import robot as R
from .commands import CommandError, CommandGate
from .node_utils import ConfigError, ThrottledLog, declare_validated
from .params import Spec
from .ros_msgs import CloudSerializer, SerializedTemplate, TfSerializer, stamp, to_seconds
from .sensors import ElevationMapSpec, LidarPattern
from .simulator import BODY_CONTACT_NAMES, SimConfig, Simulator
from .terrain import TERRAIN_NAMES, tile_geometry

NODE_NAME = "anymal_prior_sim_bridge"

SCHEMA: dict[str, Spec] = {
    "mode": Spec(str, choices=("realtime", "fast", "lockstep")),
    "terrain": Spec(str, choices=TERRAIN_NAMES),
    "difficulty": Spec(float, 0.0, 1.0),
    "seed": Spec(int, 0, 2**31 - 1),
    "command_timeout_s": Spec(float, 0.0, 3600.0),
    "stop_damping": Spec(float, 0.0, 6.0),
    "lidar_enabled": Spec(bool),
    "lidar_rate_hz": Spec(float, 0.1, 100.0),
    "lidar_azimuth_resolution_deg": Spec(float, 0.05, 10.0),
    "elevation_map_enabled": Spec(bool),
    "elevation_map_rate_hz": Spec(float, 0.1, 100.0),
    "elevation_map_size_m": Spec(float, 0.4, 20.0),
    "elevation_map_resolution_m": Spec(float, 0.01, 1.0),
    "elevation_map_noise_std_m": Spec(float, 0.0, 1.0),
    "duration_s": Spec(float, 0.0, 1e9),
    "video_path": Spec(str),
    "video_fps": Spec(float, 1.0, 120.0),
    "odom_frame": Spec(str),
    "base_frame": Spec(str),
    "lidar_frame": Spec(str),
    "imu_frame": Spec(str),
    "publish_tf": Spec(bool),
}

_XYZW = [1, 2, 3, 0]  # geometry_msgs/Quaternion's field order, from MuJoCo's w, x, y, z
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# the period's state: kept 2 s for a subscriber that falls behind (a recorder starved of CPU for more
# than 10 periods lost 5-9 periods of every state topic with depth 10; found by the fault harness)
STATE_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
# as tf2_ros' broadcasters and robot_state_publisher: /tf deep and volatile, the static ones latched
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _period(control_rate: float, rate: float, key: str) -> int:
    """Control periods between publications of a sensor at ``rate``; must divide exactly."""
    k = control_rate / rate
    if abs(k - round(k)) > 1e-6 or round(k) < 1:
        raise ConfigError(f"parameter '{key}': expected a rate dividing the control rate {control_rate:g} Hz, got {rate:g}")
    return int(round(k))


class SimBridge(Node):
    """One class, parameters read once, callbacks that only convert and hand over."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        p = declare_validated(self, "anymal_prior_sim", "bridge.yaml", SCHEMA)
        self.p = p
        timing = R.Timing()  # rates, gains and limits: robot.Timing / robot.Actuation, as in training
        control_rate = 1.0 / timing.control_dt
        self.lidar_every = _period(control_rate, p["lidar_rate_hz"], "lidar_rate_hz")
        self.map_every = _period(control_rate, p["elevation_map_rate_hz"], "elevation_map_rate_hz")
        spec = ElevationMapSpec(p["elevation_map_size_m"], p["elevation_map_resolution_m"])
        if abs(spec.size / spec.resolution - spec.cells) > 1e-6:
            raise ConfigError("parameter 'elevation_map_size_m': expected a multiple of elevation_map_resolution_m")
        self.sim = Simulator(SimConfig(
            terrain=p["terrain"], difficulty=p["difficulty"], seed=p["seed"], timing=timing,
            actuation=R.Actuation(),
            lidar=LidarPattern(azimuth_resolution_deg=p["lidar_azimuth_resolution_deg"]),
            elevation=spec, elevation_noise_std=p["elevation_map_noise_std_m"]))
        self.gate = CommandGate(p["command_timeout_s"], p["stop_damping"])
        self.period = 0
        # Callbacks run on the executor's thread, the physics loop on the main thread; this lock
        # keeps them from interleaving (rclpy's spin_once costs ~0.4 ms: too much to call per period).
        self.lock = threading.RLock()
        self._command = threading.Event()  # lockstep: a valid command arrived and the world may advance
        self._answer = threading.Event()   # realtime: the state last published has been answered
        self._controller_answers = False   # realtime: targets come stamped with the state they answer
        self.control_dt = timing.control_dt
        self._log_throttled = ThrottledLog(self)

        self.pub_clock = self.create_publisher(Clock, "/clock", STATE_QOS)
        self.pub_joints = self.create_publisher(JointState, "/joint_states", STATE_QOS)
        self.pub_odom = self.create_publisher(Odometry, "/odom", STATE_QOS)
        self.pub_contacts = self.create_publisher(FootContacts, "/foot_contacts", STATE_QOS)
        self.pub_body_contacts = self.create_publisher(BodyContacts, "/sim/body_contacts", STATE_QOS)
        self.pub_imu = self.create_publisher(Imu, "/imu/data", qos_profile_sensor_data)
        self.pub_cloud = self.create_publisher(PointCloud2, "/lidar/points", qos_profile_sensor_data)
        self.pub_map = self.create_publisher(ElevationMap, "/elevation_map", QoSProfile(depth=1))
        self.create_subscription(JointState, "/joint_targets", self._on_targets, RELIABLE)
        self.create_service(ResetRobot, "/sim/reset", self._on_reset)
        self.create_service(SetTerrain, "/sim/set_terrain", self._on_set_terrain)

        # the state messages are serialised once and refilled in their bytes every period: rclpy's
        # publish() of a message object converts it field by field (~28 us each, five a period);
        # publishing bytes costs ~5 us (ros_msgs.SerializedTemplate: how the bytes are found)
        stamp_slot = (("header.stamp.sec", "header.stamp.nanosec"), "i4")
        self._clock = SerializedTemplate(Clock(), {"stamp": (("clock.sec", "clock.nanosec"), "i4")})
        n = len(R.JOINT_NAMES)
        self._js = SerializedTemplate(
            JointState(name=list(R.JOINT_NAMES), position=[0.0] * n, velocity=[0.0] * n, effort=[0.0] * n),
            {"stamp": stamp_slot, "position": (("position",), "f8"), "velocity": (("velocity",), "f8"),
             "effort": (("effort",), "f8")})
        od = Odometry()
        od.header.frame_id, od.child_frame_id = p["odom_frame"], p["base_frame"]
        xyz = lambda pre: tuple(f"{pre}.{c}" for c in "xyz")  # noqa: E731
        self._od = SerializedTemplate(od, {
            "stamp": stamp_slot, "position": (xyz("pose.pose.position"), "f8"),
            "quat_xyzw": (tuple(f"pose.pose.orientation.{c}" for c in "xyzw"), "f8"),
            "lin_vel": (xyz("twist.twist.linear"), "f8"), "ang_vel": (xyz("twist.twist.angular"), "f8")})
        imu = Imu()
        imu.header.frame_id = p["imu_frame"]
        self._imu = SerializedTemplate(imu, {
            "stamp": stamp_slot, "quat_xyzw": (tuple(f"orientation.{c}" for c in "xyzw"), "f8"),
            "gyro": (xyz("angular_velocity"), "f8"), "acc": (xyz("linear_acceleration"), "f8")})
        nf = len(R.FOOT_NAMES)
        fc = FootContacts(foot_names=list(R.FOOT_NAMES), in_contact=[False] * nf, normal_force=[0.0] * nf)
        fc.header.frame_id = p["base_frame"]
        self._fc = SerializedTemplate(fc, {"stamp": stamp_slot, "in_contact": (("in_contact",), "?"),
                                           "normal_force": (("normal_force",), "f4")})
        # a message object, not a SerializedTemplate: marking its bool sequence after the string
        # sequence failed 3 times in 20 starts of a test process (stray padding bytes), and nine
        # bools convert and publish in ~8 us
        self._bc = BodyContacts(body_names=list(BODY_CONTACT_NAMES), in_contact=[False] * len(BODY_CONTACT_NAMES))
        self._bc.header.frame_id = p["base_frame"]
        self._cloud = CloudSerializer(p["lidar_frame"])
        em = ElevationMap(resolution=spec.resolution, size_x=spec.cells, size_y=spec.cells,
                          heights=[0.0] * (spec.cells * spec.cells))
        em.header.frame_id = p["odom_frame"]
        self._map = SerializedTemplate(em, {"stamp": stamp_slot, "center": (("center.x", "center.y"), "f8"),
                                            "heights": (("heights",), "f4")})

        self._init_frames()

        self.video = None
        if p["video_path"]:
            from .render import SceneRenderer, VideoWriter
            self.renderer, self.video = SceneRenderer(self.sim.model, 640, 360), VideoWriter(p["video_path"], p["video_fps"])
            self.video_every = max(1, int(round(control_rate / p["video_fps"])))
        self.get_logger().info(
            f"{p['mode']} at {1.0 / timing.physics_dt:g} Hz physics / {control_rate:g} Hz control on "
            f"'{p['terrain']}' (difficulty {p['difficulty']:g}, seed {p['seed']}); joints {', '.join(R.JOINT_NAMES)}")

    def _init_frames(self) -> None:
        """/robot_description and /tf_static once (latched); the /tf template filled every state."""
        from .urdf import urdf_xml

        p = self.p
        self.pub_description = self.create_publisher(String, "/robot_description", LATCHED)
        self.pub_description.publish(String(data=urdf_xml(p["base_frame"], p["lidar_frame"], p["imu_frame"])))
        self._tf = None
        if not p["publish_tf"]:
            return
        moving, fixed = R.kinematic_tree(p["base_frame"], p["lidar_frame"], p["imu_frame"])
        self.pub_tf = self.create_publisher(TFMessage, "/tf", TF_QOS)
        self.pub_tf_static = self.create_publisher(TFMessage, "/tf_static", LATCHED)
        static = TfSerializer([(j.parent, j.child) for j in fixed])
        static.set_stamp(self.sim.time)
        static.translations[...] = np.stack([j.origin for j in fixed])
        self.pub_tf_static.publish(static.serialized())
        # odom -> base, then the joints in JOINT_NAMES order: translations fixed but the base's
        self._tf = TfSerializer([(p["odom_frame"], p["base_frame"])] + [(j.parent, j.child) for j in moving])
        self._tf.translations[...] = np.stack([np.zeros(3)] + [j.origin for j in moving])
        self._tf_base = self._tf.translation(0)
        self._tf_rot = np.zeros((1 + len(moving), 4))

    # --- callbacks: convert and hand over --------------------------------------------------
    def _on_targets(self, msg: JointState) -> None:
        try:
            with self.lock:
                acc = self.gate.submit(self.sim.time, msg.name, msg.position, msg.velocity, msg.effort)
                now = self.sim.time
        except CommandError as e:
            self._log_throttled("error", f"rejected /joint_targets: {e}; keeping the last valid target")
            return
        if acc.clamped:
            self._log_throttled("warning", f"/joint_targets clamped to joint limits: {acc.clamped}")
        # lock-step advances on an answer to the current state (or an unstamped target): a second
        # answer to a state already stepped from (a controller answering a republished state twice)
        # must not step the world again with a target computed for the state before
        t = to_seconds(msg.header.stamp)
        answers_current = t > 0.0 and t >= now - 1e-6  # stamped with the state last published
        if self.p["mode"] != "lockstep" or t == 0.0 or answers_current:
            self._command.set()
        if answers_current:
            self._controller_answers = True
            self._answer.set()


    def _on_reset(self, req: ResetRobot.Request, res: ResetRobot.Response) -> ResetRobot.Response:
        with self.lock:
            return self._reset(req, res)

    def _reset(self, req: ResetRobot.Request, res: ResetRobot.Response) -> ResetRobot.Response:
        xy = None if req.use_spawn else (req.x, req.y)
        try:
            self.sim.reset(xy, req.yaw)
        except ValueError as e:
            self.get_logger().error(f"/sim/reset refused: {e}")
            res.success, res.message = False, str(e)
            return res
        self.gate.reset()
        res.success, res.message = True, f"reset at {tuple(np.round(self.sim.base_state().position, 3))}"
        self._publish_state()
        return res

    def _on_set_terrain(self, req: SetTerrain.Request, res: SetTerrain.Response) -> SetTerrain.Response:
        with self.lock:
            return self._set_terrain(req, res)

    def _set_terrain(self, req: SetTerrain.Request, res: SetTerrain.Response) -> SetTerrain.Response:
        try:
            self.sim.set_terrain(req.name, req.difficulty, req.seed, tile_geometry(req.tile_size, req.obstacle_count))
        except ValueError as e:
            self.get_logger().error(f"/sim/set_terrain refused: {e}")
            res.success, res.message = False, str(e)
            return res
        self.gate.reset()
        if self.video is not None:
            from .render import SceneRenderer
            self.renderer.close()
            self.renderer = SceneRenderer(self.sim.model, 640, 360)
        tp = self.sim.config.terrain_params
        res.success, res.message = True, (f"terrain '{req.name}' difficulty {req.difficulty:g} seed {req.seed}, "
                                          f"{tp.tile_size:g} m tiles, {tp.obstacle_count[0]}-{tp.obstacle_count[1]} obstacles a tile")
        self._publish_state()
        return res

    # --- the loop ------------------------------------------------------------------------
    def advance(self) -> None:
        """One control period: apply the gated target, step physics, publish."""
        with self.lock:
            self._advance()

    def _advance(self) -> None:
        self.sim.set_joint_targets(self.gate.target(self.sim.time, self.sim.joint_state()[1]))
        self.sim.step_control()
        self.period += 1
        self._answer.clear()
        self._publish_state()
        if self.p["lidar_enabled"] and self.period % self.lidar_every == 0:
            pts, rings = self.sim.lidar_scan()
            self.pub_cloud.publish(self._cloud.serialize(pts, rings, self.sim.time))
        if self.p["elevation_map_enabled"] and self.period % self.map_every == 0:
            self._publish_map()
        if self.video is not None and self.period % self.video_every == 0:
            self.video.add(self.renderer.frame(self.sim.data))

    def _publish_state(self) -> None:
        st = stamp(self.sim.time)
        for tpl in (self._clock, self._js, self._od, self._imu, self._fc):
            tpl.set_stamp(st)
        self.pub_clock.publish(self._clock.serialized())
        js = self._js
        q, js["velocity"], js["effort"] = self.sim.joint_state()
        js["position"] = q
        self.pub_joints.publish(js.serialized())
        base = self.sim.base_state()
        od = self._od
        od["position"], od["quat_xyzw"] = base.position, base.quat_wxyz[_XYZW]
        od["lin_vel"], od["ang_vel"] = base.lin_vel_body, base.ang_vel_body
        self.pub_odom.publish(od.serialized())
        if self._tf is not None:  # what /odom and /joint_states say, as frames
            tf, rot = self._tf, self._tf_rot
            tf.set_stamp(st)
            self._tf_base[...] = base.position
            rot[0] = base.quat_wxyz[_XYZW]
            rot[1:] = R.joint_rotations_xyzw(q)
            tf.rotations[...] = rot
            self.pub_tf.publish(tf.serialized())
        imu = self._imu
        quat, imu["gyro"], imu["acc"] = self.sim.imu()
        imu["quat_xyzw"] = quat[_XYZW]
        self.pub_imu.publish(imu.serialized())
        fc = self._fc
        fc["in_contact"], fc["normal_force"] = self.sim.foot_contacts()
        self.pub_contacts.publish(fc.serialized())
        self._bc.header.stamp = st
        self._bc.in_contact = self.sim.body_contacts().tolist()
        self.pub_body_contacts.publish(self._bc)

    def _publish_map(self) -> None:
        centre, h = self.sim.elevation_map()
        m = self._map
        m.set_stamp(self.sim.time)
        m["center"], m["heights"] = centre, h.reshape(-1)  # ix-major, as documented
        self.pub_map.publish(m.serialized())

    def run(self, executor: SingleThreadedExecutor) -> None:
        mode, duration = self.p["mode"], self.p["duration_s"]
        self.spin_error: BaseException | None = None
        self.spinner = threading.Thread(target=self._spin, args=(executor,), name="ros-executor", daemon=True)
        self.spinner.start()
        with self.lock:
            self._publish_state()
        subs_seen = 0
        self.wall0, self.sim0 = time.monotonic(), self.sim.time
        pace_wall0, pace_sim0 = self.wall0, self.sim0
        while rclpy.ok() and not STOP.is_set() and (duration <= 0 or self.sim.time < duration - 1e-9):
            if self.spin_error is not None:  # no callbacks run any more: stop, do not run on deaf
                raise CallbackError(f"a callback raised {type(self.spin_error).__name__}: {self.spin_error}")
            if mode == "lockstep":
                got = self._command.wait(timeout=0.05)
                # a new controller: give it the current state to answer, once it hears both inputs it
                # pairs (its /odom subscription can match after its /joint_states one: then the first
                # republished state reached it without odometry, and it answered that one unpaired)
                n = self.pub_joints.get_subscription_count() + self.pub_odom.get_subscription_count()
                if n > subs_seen:
                    with self.lock:
                        self._publish_state()
                subs_seen = n
                if got:
                    self._command.clear()
                    self.advance()
                continue
            self.advance()
            if mode == "realtime":
                lag = (self.sim.time - pace_sim0) - (time.monotonic() - pace_wall0)
                if lag > 0:
                    STOP.wait(lag)  # pacing to the wall clock
                # A controller that answers each state (targets stamped with it) gets its answer in
                # before the world steps on, as on the robot: a period that ran long (the video frame,
                # the LiDAR scan) left it no time, and stepping on would apply the target of the state
                # before, a delay the policy never saw in training (the prior fell within 2 s of the
                # demo's goal). Wait up to a period for it, then pace on from there: the run slows
                # for that period, it does not burst to catch up.
                if self._controller_answers and not self._answer.is_set():
                    self._controller_answers = self._answer.wait(timeout=self.control_dt)
                    pace_wall0, pace_sim0 = time.monotonic(), self.sim.time
                elif lag < -self.control_dt:
                    pace_wall0, pace_sim0 = time.monotonic(), self.sim.time  # far behind: no burst either

    def _spin(self, executor: SingleThreadedExecutor) -> None:
        try:
            executor.spin()
        except ExternalShutdownException:
            pass
        except Exception as e:  # noqa: BLE001 - reported, and the main loop stops the bridge
            self.get_logger().fatal("executor thread died:\n" + traceback.format_exc())
            self.spin_error = e

    def close(self) -> None:
        if self.video is not None:
            self.video.close()
            self.renderer.close()


class CallbackError(RuntimeError):
    """A subscription or service callback raised: the bridge stops rather than run deaf."""


STOP = threading.Event()  # set by the first Ctrl-C / SIGTERM: the main loop ends after its period


def _interrupt(signum: int, frame) -> None:
    # the loop ends between periods, so a period's messages go out whole: raising here stopped the
    # bridge inside _publish_state, after /clock and before /joint_states of its last period (found
    # by the fault harness, 2 stops in 10: that stamp's state was in no bag). A second signal stops
    # it wherever it is.
    if STOP.is_set():
        raise KeyboardInterrupt(signal.Signals(signum).name)
    STOP.set()


def main(args: list[str] | None = None) -> int:
    # rclpy's own handler shuts the context down from its signal thread while the executor thread
    # is inside a wait: about 1 in 30 Ctrl-C's then crashed with SIGSEGV (measured under load).
    # Here Ctrl-C and SIGTERM only interrupt the main loop, which then stops the executor, joins
    # its thread and shuts down in order (and an MP4 being written gets closed).
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        node = SimBridge()
    except (ConfigError, ValueError) as e:
        rclpy.logging.get_logger(NODE_NAME).fatal(f"configuration error: {e}")
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    try:
        node.run(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except CallbackError as e:
        node.get_logger().fatal(f"stopping: {e}")
        code = 1
    finally:
        node.close()
        executor.shutdown(timeout_sec=5.0)  # wakes the executor thread's wait and ends its spin
        if getattr(node, "spinner", None) is not None:
            node.spinner.join(timeout=5.0)  # a thread left inside rcl_wait aborts the process at exit
            if node.spinner.is_alive():
                node.get_logger().error("the executor thread did not stop within 5 s")
        wall = time.monotonic() - getattr(node, "wall0", time.monotonic())
        rtf = (node.sim.time - getattr(node, "sim0", 0.0)) / wall if wall > 0 else float("nan")
        node.get_logger().info(f"stopped at sim time {node.sim.time:.3f} s after {wall:.3f} s wall "
                               f"(real-time factor {rtf:.2f}); commands accepted {node.gate.accepted}, "
                               f"rejected {node.gate.rejected}")
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
