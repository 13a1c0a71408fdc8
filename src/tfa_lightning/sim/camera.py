"""The fixed camera over the work area: RGB and segmentation, TinyRenderer or EGL.

The camera looks at the table from the side opposite the robot, so the arm is
at the top of the frame and the image's +u direction (right) is world +y: a
push "from left to right" moves the object along ``Camera.right``.

Two held-out scene factors (``sim/factors.py``) change it for one episode:
``set_pose`` shifts and turns the view, ``set_light`` changes the light.
``reset_scene`` restores the nominal view and light, which render exactly as
the fixed camera always has. ``right`` stays the nominal camera's: it defines
the push direction, and a factor must not change the task.
"""

from __future__ import annotations

import pkgutil
import warnings

import numpy as np
import pybullet as p

EYE = (0.90, 0.0, 0.85)
TARGET = (0.38, 0.0, 0.0)
UP = (0.0, 0.0, 1.0)
FOV = 45.0  # degrees; frames the table's work area and the arm at home
RENDERERS = ("tiny", "egl")
LIGHT = (0.4, 0.2, 1.0)  # mostly ambient light: white objects stay white from this viewpoint
# The nominal light: getCameraImage keywords. The renderer keeps a light colour it was once given,
# so white is always passed (it renders exactly as passing none did).
NOMINAL_LIGHT = {"lightDirection": LIGHT, "lightColor": (1.0, 1.0, 1.0), "lightAmbientCoeff": 0.8,
                 "lightDiffuseCoeff": 0.3, "lightSpecularCoeff": 0.05}


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation of ``v`` about the unit ``axis``."""
    return v * np.cos(angle) + np.cross(axis, v) * np.sin(angle) + axis * (axis @ v) * (1 - np.cos(angle))


class Camera:
    """Renders one physics client from a fixed pose; ``renderer`` is the backend actually used."""

    def __init__(self, bc, image_size: int, renderer: str = "tiny") -> None:
        if renderer not in RENDERERS:
            raise ValueError(f"sim.renderer={renderer!r}: use one of {RENDERERS}")
        if int(image_size) < 8:
            raise ValueError(f"sim.image_size={image_size!r}: use an int >= 8")
        self.bc = bc
        self.size = int(image_size)
        self.proj = bc.computeProjectionMatrixFOV(FOV, 1.0, 0.05, 3.0)
        self.reset_scene()
        # Row 0 of the (column-major) view matrix is the camera's x axis in world coordinates.
        view = np.array(self.view).reshape(4, 4).T
        right = view[0, :3].copy()
        right[2] = 0.0
        self.right = right / np.linalg.norm(right)
        self.renderer = "tiny"
        self._plugin = -1
        if renderer == "egl":
            self._load_egl()

    def _load_egl(self) -> None:
        loader = pkgutil.get_loader("eglRenderer")
        plugin = self.bc.loadPlugin(loader.get_filename(), "_eglRendererPlugin") if loader else -1
        if plugin < 0:
            warnings.warn("sim.renderer=egl: the EGL plugin is not available here; falling back to TinyRenderer", stacklevel=2)
            return
        self._plugin = plugin
        self.renderer = "egl"

    def reset_scene(self) -> None:
        """The nominal view and light (every episode starts from them)."""
        self.eye = np.array(EYE, dtype=np.float64)
        self.view = self.bc.computeViewMatrix(EYE, TARGET, UP)
        self.light = dict(NOMINAL_LIGHT)

    def set_pose(self, shift, turn) -> None:
        """Move the eye by ``shift`` (m, world x y z) and turn the view by ``turn`` = (yaw, pitch, roll) rad.

        Yaw turns about the world's vertical, pitch about the camera's right axis, roll about
        the viewing direction.
        """
        yaw, pitch, roll = (float(a) for a in turn)
        eye = np.array(EYE) + np.asarray(shift, dtype=np.float64)
        look = np.array(TARGET) - np.array(EYE)
        look = _rotate(look, np.array(UP), yaw)
        side = np.cross(look, UP)
        look = _rotate(look, side / np.linalg.norm(side), pitch)
        up = _rotate(np.array(UP, dtype=np.float64), look / np.linalg.norm(look), roll)
        self.eye = eye
        self.view = self.bc.computeViewMatrix(eye.tolist(), (eye + look).tolist(), up.tolist())

    def set_light(self, direction, colour, ambient: float, diffuse: float) -> None:
        """Light from ``direction`` (world, towards the light) with an RGB ``colour`` in [0, 1]."""
        self.light = {"lightDirection": [float(v) for v in direction], "lightColor": [float(c) for c in colour],
                      "lightAmbientCoeff": float(ambient), "lightDiffuseCoeff": float(diffuse),
                      "lightSpecularCoeff": NOMINAL_LIGHT["lightSpecularCoeff"]}

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """RGB uint8 [S,S,3] and the raw body-id segmentation int32 [S,S] (-1 = nothing)."""
        _, _, rgba, _, seg = self.bc.getCameraImage(
            self.size, self.size, self.view, self.proj,
            renderer=p.ER_BULLET_HARDWARE_OPENGL if self.renderer == "egl" else p.ER_TINY_RENDERER,
            shadow=0, **self.light,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.size, self.size, 4)[..., :3]
        return np.ascontiguousarray(rgb), np.asarray(seg, dtype=np.int32).reshape(self.size, self.size)

    def pixel(self, point) -> tuple[float, float]:
        """Image (u, v) in pixels of a world point; for tests and figures."""
        view = np.array(self.view).reshape(4, 4).T
        proj = np.array(self.proj).reshape(4, 4).T
        clip = proj @ view @ np.append(np.asarray(point, dtype=np.float64), 1.0)
        ndc = clip[:3] / clip[3]
        return (ndc[0] + 1) / 2 * self.size, (1 - ndc[1]) / 2 * self.size

    def unproject(self, u: float, v: float, distance: float) -> np.ndarray:
        """The world point ``distance`` m from the camera along the ray through pixel (u, v)."""
        view = np.array(self.view).reshape(4, 4).T
        proj = np.array(self.proj).reshape(4, 4).T
        ndc = np.array([2 * u / self.size - 1, 1 - 2 * v / self.size, 0.5, 1.0])
        world = np.linalg.inv(proj @ view) @ ndc
        direction = world[:3] / world[3] - self.eye
        return self.eye + direction / np.linalg.norm(direction) * distance

    def close(self) -> None:
        if self._plugin >= 0:
            self.bc.unloadPlugin(self._plugin)
            self._plugin = -1
