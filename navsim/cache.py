"""The offline view cache: every discrete state of a scene rendered once, read back as tables.

Layout of a cache folder::

    manifest.json                 settings, their fingerprint, one entry per built scene
    scenes/<scene>/graph.npz      state graph, poses, per-state visible categories (CSR),
                                  success states per target for both setups
    scenes/<scene>/rgb.npy        uint8 (n_states, R, R, 3)  -- only when built with images
    scenes/<scene>/features.npy   float16 (n_states, 512)   -- only when built with an encoder

The fingerprint covers everything that changes what a state looks like (resolution, grid,
camera, renderer, visibility rule, encoder weights). A cache whose fingerprint or scene
hash differs from what is asked for is refused, never silently used.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from navsim import grid as G
from navsim import truth
from navsim.catalog import CATEGORIES, TARGETS, scene_name
from navsim.generator import generate_scene
from navsim.views import pixel_threshold, visible_categories
from navsim.visibility import VisibilityConfig
from navsim.world import EYE_HEIGHT, FOV, World
from reports.records import atomic_write

FORMAT = 1


class CacheError(ValueError):
    """A missing, incomplete or mismatched cache."""


@dataclass(frozen=True)
class CacheSettings:
    """Everything that determines the cached views (hashed into the fingerprint)."""

    resolution: int
    """RGB side (px)."""
    encoder: str = "none"
    """Fingerprint of the frozen encoder's weights, or "none"."""
    grid_step: float = G.STEP
    """Lattice step (m)."""
    n_yaw: int = G.N_YAW
    """Yaw steps per turn."""
    horizons: tuple[int, ...] = G.HORIZONS
    """Camera pitches (deg down)."""
    agent_radius: float = G.AGENT_RADIUS
    """Obstacle clearance (m)."""
    eye_height: float = EYE_HEIGHT
    """Camera height (m)."""
    fov: float = FOV
    """Field of view (deg)."""
    renderer: str = "pybullet-tiny"
    """The renderer that drew the views (part of the fingerprint: never mix renderers in one
    experiment)."""
    visibility: tuple[int, int] = (VisibilityConfig().resolution, VisibilityConfig().min_pixels)
    """(segmentation side in px, pixels an item needs to count as visible) of the success
    rule."""
    format: int = FORMAT
    """Cache file layout version."""

    def fingerprint(self) -> str:
        import hashlib

        text = json.dumps(asdict(self), sort_keys=True, default=list)
        return hashlib.sha1(text.encode()).hexdigest()[:16]


def default_dir(resolution: int) -> Path:
    return truth.nav_cache_dir() / f"views-r{resolution}"


def _manifest(path: Path) -> dict | None:
    file = Path(path) / "manifest.json"
    if not file.is_file():
        return None
    try:
        return json.loads(file.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CacheError(f"cache manifest {file} is corrupt: {exc}") from None


def _diff(a: dict, b: dict) -> str:
    keys = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
    return ", ".join(f"{k} {a.get(k)!r} (cache) vs {b.get(k)!r} (asked)" for k in keys)


# ---- building -------------------------------------------------------------------------
def build_scene(room: str, index: int, settings: CacheSettings, folder: Path, images: bool,
                encoder_path: str | None) -> dict:
    """Render every state of one scene and write its files; returns its manifest entry."""
    t0 = time.perf_counter()
    scene = generate_scene(room, index)
    grid = scene.grid()
    world = World()
    world.load(scene)
    res = settings.resolution
    thr = pixel_threshold(res)
    n = grid.n_states
    rgb = np.zeros((n, res, res, 3), np.uint8)
    offsets, cats = np.zeros(n + 1, np.int64), []
    for s in range(n):
        x, y, yaw, hor = grid.pose(s)
        rgb[s], seg = world.render(x, y, yaw, hor, res)
        c = visible_categories(seg, world.category_of_item, thr)
        cats.append(c)
        offsets[s + 1] = offsets[s] + len(c)
    world.close()
    out = Path(folder) / "scenes" / scene.name
    out.mkdir(parents=True, exist_ok=True)
    arrays = {"transitions": grid.transitions, "xy": grid.xy, "vis_offsets": offsets,
              "vis_categories": np.concatenate(cats) if cats else np.zeros(0, np.int16)}
    for setup, dist in truth.SETUP_DISTANCE.items():
        for target, states in truth.scene_success(room, index, dist).items():
            arrays[f"success{setup}_{target}"] = states
    _save(out / "graph.npz", lambda f: np.savez(f, **arrays))
    if images:
        _save(out / "rgb.npy", lambda f: np.save(f, rgb))
    if encoder_path:
        import torch

        from navsim.perception import encode_images, load_encoder

        torch.set_num_threads(1)  # one build process per core
        feats = encode_images(load_encoder(encoder_path), rgb).astype(np.float16)
        _save(out / "features.npy", lambda f: np.save(f, feats))
    return {"room_type": room, "index": index, "scene_hash": truth.scene_hash(scene),
            "n_states": n, "seconds": round(time.perf_counter() - t0, 2)}


def _save(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """`write(fh)` to a binary file that becomes `path` at once (`atomic_write`): a reader,
    a crash or a second builder of the same scene never sees half a file."""

    def to(tmp: Path) -> None:
        with tmp.open("wb") as fh:
            write(fh)

    atomic_write(path, to)


def _build_one(args) -> dict:
    return build_scene(*args)


def open_for_build(folder: Path, settings: CacheSettings, images: bool, force: bool,
                   encoder_path: str | None = None) -> dict:
    """The manifest to add scenes to; refuses a folder built with other settings."""
    folder = Path(folder)
    man = _manifest(folder)
    want = {"settings": asdict(settings), "fingerprint": settings.fingerprint(),
            "images": images, "encoder_path": encoder_path, "scenes": {}}
    same = man is not None and man.get("fingerprint") == want["fingerprint"] \
        and man.get("images") == images
    if man is not None and not same and not force:
        detail = _diff({**man.get("settings", {}), "images": man.get("images")},
                       {**want["settings"], "images": images})
        raise CacheError(f"cache {folder} was built with other settings ({detail}); "
                         "use another --cache-dir or --force to rebuild it")
    if same:
        return man  # --force on matching settings rebuilds the scenes asked for, keeps the rest
    if not images and encoder_path is None:
        raise CacheError("a cache needs a visual input: store the views (--images) or encoder "
                         "features (--encoder; train one with `oih nav perception train`)")
    try:
        if man is not None:  # --force over other settings: the old scenes are unusable
            shutil.rmtree(folder / "scenes", ignore_errors=True)
        folder.mkdir(parents=True, exist_ok=True)
        write_manifest(folder, want)
    except OSError as exc:
        raise CacheError(f"cannot write cache folder {folder}: {exc.strerror}") from None
    return want


def write_manifest(folder: Path, man: dict) -> None:
    text = json.dumps(man, indent=1, default=list).encode()
    _save(Path(folder) / "manifest.json", lambda f: f.write(text))


def build(folder: Path, settings: CacheSettings, scenes: list[tuple[str, int]], images: bool,
          encoder_path: str | None, workers: int, force: bool = False, progress=None) -> dict:
    """Build `scenes` into `folder` with `workers` processes; returns the manifest."""
    man = open_for_build(folder, settings, images, force, encoder_path)
    jobs = [(room, index, settings, Path(folder), images, encoder_path)
            for room, index in scenes]

    def done(entry: dict) -> None:
        # re-read before writing: another build may be adding scenes to the same folder
        latest = _manifest(Path(folder)) or man
        if latest.get("fingerprint") == man["fingerprint"]:
            man["scenes"] = {**latest.get("scenes", {}), **man["scenes"]}
        man["scenes"][scene_name(entry["room_type"], entry["index"])] = entry
        write_manifest(Path(folder), man)
        if progress:
            progress(entry)

    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            done(_build_one(job))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
            for fut in as_completed([ex.submit(_build_one, j) for j in jobs]):
                done(fut.result())
    return man


# ---- reading --------------------------------------------------------------------------
# Scene tables read once per process: every CachedViews of one cache shares them (a batched
# trainer opens tens of envs on the same cache; each reading every scene was most of its
# start-up and memory). Keyed by folder, fingerprint and scene hash, so a rebuilt cache is
# read anew.
_TABLES: dict[tuple[str, str, str, str], dict] = {}


class CachedViews:
    """The table-look-up twin of `navsim.views.LiveViews`."""

    def __init__(self, resolution: int, cache_dir: str | Path | None = None,
                 encoder: str | None = None):
        self.folder = Path(cache_dir) if cache_dir else default_dir(resolution)
        man = _manifest(self.folder)
        if man is None:
            raise CacheError(f"no view cache at {self.folder}; build it with "
                             f"`oih nav cache build --resolution {resolution}`")
        self.manifest = man
        have = man.get("settings", {})
        enc = have.get("encoder", "none")
        if encoder is not None:
            from navsim.perception import encoder_fingerprint

            enc = encoder_fingerprint(encoder)
        else:
            path = man.get("encoder_path")
            if path and enc != "none":
                from navsim.perception import encoder_fingerprint

                if not Path(path).is_file() or encoder_fingerprint(path) != enc:
                    raise CacheError(f"cache {self.folder} was built with encoder {path} "
                                     "which has changed or gone since; rebuild the cache")
        want = CacheSettings(resolution=int(resolution), encoder=enc)
        if man.get("fingerprint") != want.fingerprint():
            raise CacheError(f"cache {self.folder} was built with other settings "
                             f"({_diff(have, json.loads(json.dumps(asdict(want))))}); "
                             "rebuild it or pass the matching options")
        self.has_rgb = bool(man.get("images"))
        self.has_features = enc != "none"
        self._scenes: dict[str, dict] = {}

    def require(self, scenes: list[tuple[str, int]], split: str) -> None:
        """Refuse up front when any of `scenes` is missing from the cache."""
        missing = [scene_name(r, i) for r, i in scenes
                   if scene_name(r, i) not in self.manifest["scenes"]]
        if missing:
            rooms = ",".join(sorted({m.rsplit("_", 1)[0] for m in missing}))
            raise CacheError(f"the cache {self.folder} lacks {len(missing)} scene(s) this env "
                             f"needs (e.g. {missing[0]}); build them with `oih nav cache build "
                             f"--split {split} --rooms {rooms}`")

    def load(self, room: str, index: int):
        scene = generate_scene(room, index)
        entry = self.manifest["scenes"].get(scene.name)
        if entry is None:
            raise CacheError(f"scene {scene.name} is not in the cache {self.folder}; build it "
                             "with `oih nav cache build`")
        if scene.name not in self._scenes:  # checked once per scene: the hash reprs it all
            if entry["scene_hash"] != truth.scene_hash(scene):
                raise CacheError(f"cache entry of {scene.name} is stale (the generator "
                                 "changed); rebuild the cache")
            key = (str(self.folder.resolve()), self.manifest["fingerprint"], scene.name,
                   entry["scene_hash"])
            if key not in _TABLES:
                _TABLES[key] = self._read(scene.name, room)
            self._scenes[scene.name] = _TABLES[key]
        d = self._scenes[scene.name]
        self.__dict__.update(transitions=d["transitions"], _d=d)
        return scene

    def _read(self, name: str, room: str) -> dict:
        base = self.folder / "scenes" / name
        try:
            with np.load(base / "graph.npz") as g:
                d = {k: g[k] for k in g.files}
            if self.has_rgb:
                d["rgb"] = np.load(base / "rgb.npy", mmap_mode="r")
            if self.has_features:
                d["features"] = np.load(base / "features.npy", mmap_mode="r")
        except (OSError, ValueError, KeyError) as exc:
            raise CacheError(f"cache files of {name} in {self.folder} are unreadable: {exc}") \
                from None
        offs, cats = d["vis_offsets"], d["vis_categories"]
        d["visible"] = [tuple(CATEGORIES[c] for c in cats[offs[s]:offs[s + 1]])
                        for s in range(len(offs) - 1)]
        xy = d["xy"]
        d["poses"] = [(float(xy[c][0]), float(xy[c][1]), 45.0 * yaw, float(G.HORIZONS[h]))
                      for c in range(len(xy)) for yaw in range(G.N_YAW)
                      for h in range(len(G.HORIZONS))]
        d["targets"] = TARGETS[room]
        return d

    def distances(self, target: str, setup: int) -> np.ndarray:
        """BFS distances to the cached success states of `target` (memoised)."""
        key = f"dist{setup}_{target}"
        if key not in self._d:
            self._d[key] = G.bfs_to(self._d["transitions"], self._d[f"success{setup}_{target}"])
        return self._d[key]

    def observe(self, state: int) -> dict:
        obs = {}
        if self.has_rgb:
            obs["rgb"] = np.array(self._d["rgb"][state])
        if self.has_features:
            obs["features"] = self._d["features"][state].astype(np.float32)
        return obs

    def rgb(self, state: int) -> np.ndarray | None:
        return np.array(self._d["rgb"][state]) if self.has_rgb else None

    def visible(self, state: int) -> tuple[str, ...]:
        return self._d["visible"][state]

    def pose(self, state: int) -> tuple[float, float, float, float]:
        return self._d["poses"][state]

    def close(self) -> None:
        self._scenes.clear()
