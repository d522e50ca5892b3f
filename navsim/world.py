"""PyBullet scene building and the egocentric camera (DIRECT mode, CPU TinyRenderer only).

Every item of a scene becomes one multi-body whose links are its parts, so the
segmentation mask (body ids) maps each pixel to an item and so to a category id.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys

import numpy as np

from navsim.catalog import CATEGORY_INDEX
from navsim.scene import Scene


@contextlib.contextmanager
def _quiet_stderr():
    """Silence fd 2 (pybullet prints a "build time" banner there on import and connect)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


with _quiet_stderr():
    import pybullet as pb


EYE_HEIGHT = 1.5  # camera height above the floor (m)
FOV = 90.0  # vertical field of view (deg); images are square, so horizontal too
NEAR, FAR = 0.02, 12.0
_LIGHT = dict(
    lightDirection=[0.4, 0.6, 1.0],
    lightColor=[1, 1, 1],
    lightAmbientCoeff=0.6,
    lightDiffuseCoeff=0.45,
    lightSpecularCoeff=0.02,
    shadow=0,
)


class World:
    """One PyBullet client holding one scene at a time."""

    def __init__(self) -> None:
        with _quiet_stderr():
            self.client = pb.connect(pb.DIRECT)
        self.scene: Scene | None = None
        self.item_of_body = np.zeros(0, np.int32)
        self._proj = pb.computeProjectionMatrixFOV(FOV, 1.0, NEAR, FAR)

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        try:
            self.close()
        except Exception:
            pass

    # ---- scene ------------------------------------------------------------------
    def load(self, scene: Scene) -> None:
        if self.scene == scene:
            return
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        bodies = []
        for k, item in enumerate(scene.items):
            vis = []
            for part in item.parts:
                kw = dict(rgbaColor=list(part.rgba), physicsClientId=c)
                if part.shape == "box":
                    v = pb.createVisualShape(pb.GEOM_BOX, halfExtents=list(part.dims), **kw)
                elif part.shape == "cylinder":
                    v = pb.createVisualShape(
                        pb.GEOM_CYLINDER, radius=part.dims[0], length=part.dims[1], **kw
                    )
                else:
                    v = pb.createVisualShape(pb.GEOM_SPHERE, radius=part.dims[0], **kw)
                vis.append(v)
            n = len(vis)
            body = pb.createMultiBody(
                0,
                -1,
                -1,
                basePosition=list(item.pos),
                baseOrientation=pb.getQuaternionFromEuler([0, 0, item.quarter * math.pi / 2]),
                linkMasses=[0] * n,
                linkCollisionShapeIndices=[-1] * n,
                linkVisualShapeIndices=vis,
                linkPositions=[list(p.offset) for p in item.parts],
                linkOrientations=[pb.getQuaternionFromEuler(list(p.rpy)) for p in item.parts],
                linkInertialFramePositions=[[0, 0, 0]] * n,
                linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
                linkParentIndices=[0] * n,
                linkJointTypes=[pb.JOINT_FIXED] * n,
                linkJointAxis=[[0, 0, 1]] * n,
                physicsClientId=c,
            )
            bodies.append((body, k))
        top = max(b for b, _ in bodies)
        self.item_of_body = -np.ones(top + 2, np.int32)  # index body + 1; -1 -> background
        for body, k in bodies:
            self.item_of_body[body + 1] = k
        self.category_of_item = np.array(
            [CATEGORY_INDEX[it.category] for it in scene.items], np.int32
        )
        self.scene = scene

    # ---- camera -----------------------------------------------------------------
    @staticmethod
    def view_matrix(x: float, y: float, yaw_deg: float, horizon_deg: float) -> list[float]:
        yaw, hor = math.radians(yaw_deg), math.radians(horizon_deg)
        fx, fy = math.cos(yaw) * math.cos(hor), math.sin(yaw) * math.cos(hor)
        fz = -math.sin(hor)
        up = (math.cos(yaw) * math.sin(hor), math.sin(yaw) * math.sin(hor), math.cos(hor))
        eye = (x, y, EYE_HEIGHT)
        return pb.computeViewMatrix(eye, (x + fx, y + fy, EYE_HEIGHT + fz), up)

    def raw(self, view: list[float], size: int, seg: bool = True):
        """The bare `getCameraImage` call the env makes (used by the benchmark too)."""
        flags = 0 if seg else pb.ER_NO_SEGMENTATION_MASK
        return pb.getCameraImage(
            size,
            size,
            view,
            self._proj,
            renderer=pb.ER_TINY_RENDERER,
            flags=flags,
            physicsClientId=self.client,
            **_LIGHT,
        )

    def render(
        self, x: float, y: float, yaw_deg: float, horizon_deg: float, size: int, seg: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """RGB (size x size x 3 uint8) and, if `seg`, the item index per pixel (-1: none)."""
        _, _, rgba, _, mask = self.raw(self.view_matrix(x, y, yaw_deg, horizon_deg), size, seg)
        rgb = np.asarray(rgba, np.uint8).reshape(size, size, 4)[:, :, :3].copy()
        if not seg:
            return rgb, None
        return rgb, self._items(mask, size)

    def _items(self, mask, size: int) -> np.ndarray:
        mask = np.asarray(mask, np.int64).reshape(size, size)
        return self.item_of_body[np.clip(mask, -1, len(self.item_of_body) - 2) + 1]

    def render_depth(
        self, x: float, y: float, yaw_deg: float, horizon_deg: float, size: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB, item index per pixel and the raw depth buffer (in [0, 1]; metres via
        `navsim.labels.metric_depth`) of one render: the same call as `render`."""
        _, _, rgba, depth, mask = self.raw(self.view_matrix(x, y, yaw_deg, horizon_deg), size)
        rgb = np.asarray(rgba, np.uint8).reshape(size, size, 4)[:, :, :3].copy()
        return rgb, self._items(mask, size), np.asarray(depth, np.float32).reshape(size, size)
