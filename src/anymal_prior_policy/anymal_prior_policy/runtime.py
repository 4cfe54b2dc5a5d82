"""Running the exported policies outside training, without ROS: the low-level prior, the student,
and the one way latents are formed for the prior (``latent.py``).

Everything an export must agree with is built here from the shared modules (robot constants,
observation layouts, perception patterns) and compared field by field before a network is loaded.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import numpy as np

from anymal_prior_sim import robot as R

from .latent import STILL_AMPLITUDE, LatentParams, propagate
from .manifest import LOWLEVEL_FORMAT, ManifestError, check_manifest, load_manifest
from .observations import HIGHLEVEL_ACTION, lowlevel_policy, student_policy
from .onnx_policy import OnnxPolicy, session

STUDENT_FORMAT = "anymal_prior.student_policy/1"


def lowlevel_expectations(channels: int) -> dict:
    """What a low-level export must say to run on this code (training's export adds its FLD stats)."""
    layout = lowlevel_policy(channels)
    timing, act = R.Timing(), R.Actuation()
    return {"observation": layout.manifest(), "observation_size": layout.size, "joint_names": list(R.JOINT_NAMES),
            "default_joint_pos": R.DEFAULT_Q.tolist(),
            "rates": {"physics_hz": 1.0 / timing.physics_dt, "policy_hz": 1.0 / timing.control_dt},
            "actuation": act.manifest(), "latent": {"still_amplitude": STILL_AMPLITUDE}}


def student_expectations(scan_points: int, cone_bins: int, latent_channels: int = 4) -> dict:
    layout = student_policy(scan_points, cone_bins, latent_channels)
    timing = R.Timing()
    return {"observation": layout.manifest(), "observation_size": layout.size, "joint_names": list(R.JOINT_NAMES),
            "action": [{"name": n, "size": s} for n, s in HIGHLEVEL_ACTION],
            "rates": {"policy_hz": 1.0 / timing.control_dt}, "actuation": R.Actuation().manifest()}


@dataclass
class Proprio:
    """One control step's proprioception, JOINT_NAMES order, base frame."""

    lin_vel: np.ndarray     # [3] m/s
    ang_vel: np.ndarray     # [3] rad/s
    gravity: np.ndarray     # [3] unit
    joint_pos: np.ndarray   # [12] rad
    joint_vel: np.ndarray   # [12] rad/s


class LowLevel:
    """The frozen prior: latent + proprioception -> joint action."""

    def __init__(self, folder: str | pathlib.Path, threads: int = 1):
        self.folder = pathlib.Path(folder)
        m = load_manifest(self.folder, LOWLEVEL_FORMAT)
        try:
            self.channels = int(m["fld"]["latent_channels"])
            self.fab_mean, self.fab_std = np.array(m["fld"]["fab_mean"]), np.array(m["fld"]["fab_std"])
            self.motions: list[dict] = m["motions"]
        except (KeyError, TypeError, ValueError) as e:
            raise ManifestError(f"{m['_path']}: field {e} missing or malformed") from None
        check_manifest(m, lowlevel_expectations(self.channels))
        if self.fab_mean.shape != (3, self.channels) or self.fab_std.shape != (3, self.channels) or (self.fab_std <= 0).any():
            raise ManifestError(f"{m['_path']}: fld.fab_mean/fab_std: expected [3, {self.channels}] with std > 0")
        self.manifest = m
        self.layout = lowlevel_policy(self.channels)
        self.policy = OnnxPolicy(self.folder / m["files"]["policy"]["path"], threads)
        self.action_scale = float(m["action"]["scale"])
        self.clip = float(m["action"]["clip"])
        self.dt = 1.0 / float(m["rates"]["policy_hz"])

    def act(self, p: Proprio, latent: LatentParams, last_action: np.ndarray) -> np.ndarray:
        obs = self.layout.build({
            "base_lin_vel": p.lin_vel[None], "base_ang_vel": p.ang_vel[None], "projected_gravity": p.gravity[None],
            "joint_pos": (p.joint_pos - R.DEFAULT_Q)[None], "joint_vel": p.joint_vel[None],
            "last_action": last_action[None], "latent": latent.observation(self.fab_mean, self.fab_std)[None]})
        return np.clip(self.policy(obs)[0].astype(np.float64), -self.clip, self.clip)

    def motion_index(self, name: str) -> int:
        names = [mo["name"] for mo in self.motions]
        if name not in names:
            raise KeyError(f"unknown motion {name!r}; the policy knows: {', '.join(names)}")
        return names.index(name)


class MotionCommander:
    """Latents for the prior from a named motion or a body twist, formed the documented way:
    the motion's encoded start latent, then propagated by f dt each tick; a new motion restarts."""

    # twist distance scales [m/s, m/s, rad/s]: a library motion is 'near' in these units
    SCALE = np.array([0.4, 0.3, 0.5])

    def __init__(self, lowlevel: LowLevel, rng: np.random.Generator | None = None):
        self.ll = lowlevel
        self.twists = np.array([mo["twist"] for mo in lowlevel.motions])
        self.kinds = [mo.get("kind", "") for mo in lowlevel.motions]
        stand = [i for i, k in enumerate(self.kinds) if k == "stand"]
        self.stand_index = stand[0] if stand else int(np.argmin(np.abs(self.twists).sum(1)))
        self.current = -1
        self.latent: LatentParams | None = None
        self.select(self.stand_index)

    def select(self, index: int) -> None:
        if index != self.current:
            self.current = index
            cmd = np.asarray(self.ll.motions[index]["start_latent"], dtype=np.float64)
            self.latent = LatentParams.from_command(cmd, self.ll.channels)

    def nearest(self, twist: np.ndarray) -> int:
        return int(self.nearest_batch(np.asarray(twist, dtype=np.float64)[None])[0])

    def nearest_batch(self, twists: np.ndarray) -> np.ndarray:
        """The library motion nearest each twist [N, 3] in ``SCALE`` units -> [N]; a twist of
        (almost) zero is the stance."""
        d = np.sum(((self.twists[None] - twists[:, None]) / self.SCALE) ** 2, -1)
        return np.where(np.all(np.abs(twists) <= 1e-3, -1), self.stand_index, np.argmin(d, -1))

    def step(self) -> LatentParams:
        """The latent for this tick; the next tick's is propagated by one policy period."""
        out = self.latent
        self.latent = propagate(self.latent, self.ll.dt)
        return out

    @property
    def name(self) -> str:
        return self.ll.motions[self.current]["name"]


class Student:
    """The distilled high-level: its GRU belief state and the latent command it ran last (which it
    observes, ``observations.student_policy``) are owned here, and reset on demand: to zero, and to
    the start latent of the manifest's ``start_motion``, as the training environment starts it."""

    def __init__(self, folder: str | pathlib.Path, lowlevel: LowLevel, scan_points: int, cone_bins: int, threads: int = 1):
        self.folder = pathlib.Path(folder)
        m = load_manifest(self.folder, STUDENT_FORMAT)
        check_manifest(m, student_expectations(scan_points, cone_bins, lowlevel.channels))
        ll_files = lowlevel.manifest["files"]
        identity = {"lowlevel": {"policy_sha256": ll_files["policy"]["sha256"], "fld_sha256": ll_files["fld"]["sha256"]}}
        check_manifest(m, identity)  # trained on this very prior and FLD
        self.manifest, self.layout = m, student_policy(scan_points, cone_bins, lowlevel.channels)
        self.ll = lowlevel
        try:
            start = lowlevel.motions[lowlevel.motion_index(m["start_motion"])]["start_latent"]
        except KeyError as e:
            raise ManifestError(f"{m['_path']}: start_motion: {e.args[0]}") from None
        self.start_command = np.asarray(start, dtype=np.float64)
        path = self.folder / m["files"]["policy"]["path"]
        self.session = session(path, threads)
        names = [i.name for i in self.session.get_inputs()]
        if names != ["obs", "h_in"]:
            raise ManifestError(f"{path}: inputs {names}, expected ['obs', 'h_in']")
        g = m["gru"]
        self.h0 = np.zeros((int(g["layers"]), 1, int(g["hidden"])), dtype=np.float32)
        self.reset()

    def reset(self) -> None:
        self.h = self.h0.copy()
        self.last_command = self.start_command.copy()

    def act(self, values: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """-> (latent command [16], joint residual [12]); advances the belief state."""
        latent = LatentParams.from_command(self.last_command, self.ll.channels).observation(self.ll.fab_mean, self.ll.fab_std)
        obs = self.layout.build({**{k: np.asarray(v)[None] for k, v in values.items()}, "latent": latent[None]})
        action, self.h = self.session.run(["action", "h_out"], {"obs": obs, "h_in": self.h})
        a = action[0].astype(np.float64)
        n = 4 * self.ll.channels
        self.last_command = a[:n].copy()
        return a[:n], a[n:n + R.NUM_JOINTS]
