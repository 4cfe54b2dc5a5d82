"""Headless pictures and videos of the robot on its terrain (MuJoCo EGL; no display needed)."""

from __future__ import annotations

import os
import pathlib

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402


class SceneRenderer:
    """A camera that follows the base from behind and above."""

    def __init__(self, model: mujoco.MjModel, width: int = 1280, height: int = 720,
                 distance: float = 3.5, azimuth: float = 135.0, elevation: float = -25.0):
        self.renderer = mujoco.Renderer(model, height, width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance, self.camera.azimuth, self.camera.elevation = distance, azimuth, elevation
        self._base = model.body("base").id

    def frame(self, data: mujoco.MjData) -> np.ndarray:
        self.camera.lookat[:] = data.xpos[self._base]
        self.renderer.update_scene(data, self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def save_png(path: str | pathlib.Path, image: np.ndarray) -> None:
    import imageio.v3 as iio

    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)


class VideoWriter:
    """MP4 (H.264 via imageio-ffmpeg's bundled binary)."""

    def __init__(self, path: str | pathlib.Path, fps: float):
        import imageio.v2 as iio

        pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
        self._w = iio.get_writer(str(path), fps=fps, codec="libx264", quality=7, macro_block_size=8)

    def add(self, image: np.ndarray) -> None:
        self._w.append_data(image)

    def close(self) -> None:
        self._w.close()
