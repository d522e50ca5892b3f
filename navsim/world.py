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
from navsim.shell import SHELL_CATEGORIES, WALL_FACE_OF_SIDE, RoomShell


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
_FAR_NEAR = np.float32(FAR * NEAR)
RENDERER = "pybullet-tiny+cast-shell"
"""What draws the views: PyBullet's TinyRenderer for the items, rays for the room shell
(`navsim.shell`). It is part of the cache fingerprint and of the success sets' key, so
none made by another renderer is reused; an encoder records it in its metadata."""
_LIGHT = dict(
    lightDirection=[0.4, 0.6, 1.0],
    lightColor=[1, 1, 1],
    lightAmbientCoeff=0.6,
    lightDiffuseCoeff=0.45,
    lightSpecularCoeff=0.02,
    shadow=0,
)


# (yaw, horizon) of the view from the middle of the room that sees face f (navsim.shell)
_PROBES = ((180.0, 0.0), (0.0, 0.0), (270.0, 0.0), (90.0, 0.0), (0.0, 89.0), (0.0, -89.0))


def _shell_faces(scene: Scene) -> dict[int, int] | None:
    """Shell face -> index of the item whose first part is that face; None unless the
    scene's floor, ceiling and four walls are boxes whose inner faces are exactly the box
    [0, W] x [0, D] x [0, H] the rays are cast in (a hand-built scene of the tests is not)."""
    W, D, H = scene.width, scene.depth, scene.height
    faces = {}
    for k, item in enumerate(scene.items):
        if item.category not in SHELL_CATEGORIES:
            continue
        part = item.parts[0] if item.parts else None
        if part is None or part.shape != "box" or item.quarter or any(part.rpy):
            return None
        lo = [item.pos[i] + part.offset[i] - part.dims[i] for i in range(3)]
        hi = [item.pos[i] + part.offset[i] + part.dims[i] for i in range(3)]
        spans = [lo[0] <= 0 and hi[0] >= W, lo[1] <= 0 and hi[1] >= D, lo[2] <= 0 and hi[2] >= H]
        if item.category == "floor":
            face, ok = 4, _near(hi[2], 0) and spans[0] and spans[1]
        elif item.category == "ceiling":
            face, ok = 5, _near(lo[2], H) and spans[0] and spans[1]
        else:
            side = _wall_side(scene, item)
            face = WALL_FACE_OF_SIDE[side]
            plane = (hi[1], lo[0], lo[1], hi[0])[side]
            ok = _near(plane, (0, W, D, 0)[side]) and spans[0 if side % 2 == 0 else 1] and spans[2]
        if not ok or face in faces:
            return None
        faces[face] = k
    return faces if len(faces) == 6 else None


def _near(a: float, b: float) -> bool:
    return abs(a - b) < 1e-6


def _wall_side(scene: Scene, item) -> int:
    """Side (0 south, 1 east, 2 north, 3 west) of a wall item, from where it stands."""
    x, y = item.pos[0], item.pos[1]
    gaps = (abs(y), abs(x - scene.width), abs(y - scene.depth), abs(x))
    return int(np.argmin(gaps))


class World:
    """One PyBullet client holding one scene at a time.

    `cast_shell` (the default) casts the room shell's pixels (`navsim.shell`) and has
    TinyRenderer draw only the items in it, about twice as fast; False, or a scene without
    a closed shell (hand-built ones of the tests), draws the whole scene with TinyRenderer,
    the reference the cast shell is tested against."""

    def __init__(self, cast_shell: bool = True) -> None:
        with _quiet_stderr():
            self.client = pb.connect(pb.DIRECT)
        self.cast_shell = bool(cast_shell)
        self.shell: RoomShell | None = None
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
        # forget the old scene first: a load that fails half way must not pass for it
        self.scene, self.shell = None, None
        pb.resetSimulation(physicsClientId=self.client)
        parts_of = [item.parts for item in scene.items]
        faces = _shell_faces(scene) if self.cast_shell else None
        shell = None
        if faces is not None:
            # the shell's faces are cast (navsim.shell); TinyRenderer draws the rest
            shell = self._calibrate_shell(scene, faces)
            for k in faces.values():
                parts_of[k] = parts_of[k][1:]
        bodies = [(self._body(scene.items[k], parts), k)
                  for k, parts in enumerate(parts_of) if parts]
        top = max(b for b, _ in bodies)
        self.item_of_body = -np.ones(top + 2, np.int32)  # index body + 1; -1 -> background
        for body, k in bodies:
            self.item_of_body[body + 1] = k
        self.category_of_item = np.array(
            [CATEGORY_INDEX[it.category] for it in scene.items], np.int32
        )
        self.scene, self.shell = scene, shell

    def _body(self, item, parts) -> int:
        c = self.client
        vis = []
        for part in parts:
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
        return pb.createMultiBody(
            0,
            -1,
            -1,
            basePosition=list(item.pos),
            baseOrientation=pb.getQuaternionFromEuler([0, 0, item.quarter * math.pi / 2]),
            linkMasses=[0] * n,
            linkCollisionShapeIndices=[-1] * n,
            linkVisualShapeIndices=vis,
            linkPositions=[list(p.offset) for p in parts],
            linkOrientations=[pb.getQuaternionFromEuler(list(p.rpy)) for p in parts],
            linkInertialFramePositions=[[0, 0, 0]] * n,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[pb.JOINT_FIXED] * n,
            linkJointAxis=[[0, 0, 1]] * n,
            physicsClientId=c,
        )

    def _calibrate_shell(self, scene: Scene, faces: dict[int, int]) -> RoomShell:
        """Each face's colour as TinyRenderer shades it: the shell's boxes alone, one small
        view of each face from the middle of the room (a flat face has one colour)."""
        body_of = {f: self._body(scene.items[k], scene.items[k].parts[:1])
                   for f, k in faces.items()}
        colors = np.zeros((6, 3), np.uint8)
        cx, cy = scene.width / 2, scene.depth / 2
        for f, (yaw, hor) in enumerate(_PROBES):
            _, _, rgba, _, mask = self.raw(self.view_matrix(cx, cy, yaw, hor), 8)
            rgb = np.asarray(rgba, np.uint8).reshape(-1, 4)[:, :3]
            on = np.asarray(mask).reshape(-1) == body_of[f]
            if not on.any():
                raise RuntimeError(f"scene {scene.name}: shell face {f} not in its probe view")
            values, counts = np.unique(rgb[on], axis=0, return_counts=True)
            colors[f] = values[np.argmax(counts)]
        pb.resetSimulation(physicsClientId=self.client)
        items = np.array([faces[f] for f in range(6)], np.int32)
        return RoomShell(scene.width, scene.depth, scene.height, colors, items, FOV)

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
        """The bare `getCameraImage` call the env makes (used by the benchmark too). With a
        cast shell it draws the items only, on white: `render` composes the view."""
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
        rgb, items, _ = self._view(x, y, yaw_deg, horizon_deg, size, seg, depth=False)
        return rgb, items

    def render_depth(
        self, x: float, y: float, yaw_deg: float, horizon_deg: float, size: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB, item index per pixel and the raw depth buffer (in [0, 1]; metres via
        `navsim.labels.metric_depth`) of one render: the same call as `render`."""
        return self._view(x, y, yaw_deg, horizon_deg, size, True, depth=True)

    def _view(self, x, y, yaw_deg, horizon_deg, size, seg, depth):
        _, _, rgba, buf, mask = self.raw(self.view_matrix(x, y, yaw_deg, horizon_deg), size, seg)
        rgba = np.asarray(rgba, np.uint8).reshape(size, size, 4)
        items = self._items(mask, size) if seg else None
        buf = np.asarray(buf, np.float32).reshape(size, size)
        if self.shell is None:
            return rgba[:, :, :3].copy(), items, buf
        face, z_shell = self.shell.cast((x, y, EYE_HEIGHT), yaw_deg, horizon_deg, size)
        # an item pixel stands where the item is nearer than the shell behind it (or where
        # TinyRenderer drew it with a NaN depth: it drew something there)
        z_items = _FAR_NEAR / (FAR - (FAR - NEAR) * buf)
        shell = (buf >= 1.0) | (z_items >= z_shell)
        # composed as one 32-bit word per pixel: three channels at once
        words = np.ascontiguousarray(rgba).view(np.uint32)[:, :, 0]
        words = np.where(shell, self.shell.words[face], words)
        rgb = words.view(np.uint8).reshape(size, size, 4)[:, :, :3].copy()
        if items is not None:
            items = np.where(shell, self.shell.items[face], items)
        if not depth:
            return rgb, items, None
        buf = np.where(shell, (FAR - _FAR_NEAR / z_shell) / (FAR - NEAR), buf)
        return rgb, items, buf.astype(np.float32)

    def _items(self, mask, size: int) -> np.ndarray:
        mask = np.asarray(mask, np.int64).reshape(size, size)
        return self.item_of_body[np.clip(mask, -1, len(self.item_of_body) - 2) + 1]
