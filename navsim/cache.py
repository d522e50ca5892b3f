"""The offline view cache: every discrete state of a scene rendered once, read back as tables.

Layout of a cache folder::

    manifest.json                 settings, their fingerprint, one entry per built scene
    scenes/<scene>/graph.npz      state graph, poses, per-state visible categories (CSR),
                                  success states per target for both setups
    scenes/<scene>/rgb.npy        uint8 (n_states, R, R, 3)  -- only when built with images
    scenes/<scene>/features.npy   float16 (n_states, C, H, W) -- only when built with an
                                  encoder: its spatial feature map, (128, 4, 4) by default

The fingerprint covers everything that changes what a state looks like (resolution, grid,
camera, renderer, visibility rule, encoder weights, the feature map's shape, the file
layout). A cache whose fingerprint or scene hash differs from what is asked for is refused,
never silently used.

Size: ``n_states x prod(feature_shape) x 2`` bytes of features plus the graph
(`cache_bytes`); the 120 scenes hold 396,768 states, so (128, 4, 4) maps take 1.63 GB.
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
from navsim.world import EYE_HEIGHT, FOV, RENDERER, World
from reports.records import atomic_write

FEATURE_VIEWS = ("map", "pooled")
"""How a cached env serves `features`: the (C, H, W) map, or (`pooled`) the map averaged
to 2 x 2 cells and flattened (C * 4 values), the input of the model before the map."""
FORMAT = 2  # 2: features are (C, H, W) maps, their shape in the settings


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
    renderer: str = RENDERER
    """The renderer that drew the views (part of the fingerprint: never mix renderers in one
    experiment)."""
    visibility: tuple[int, int] = (VisibilityConfig().resolution, VisibilityConfig().min_pixels)
    """(segmentation side in px, pixels an item needs to count as visible) of the success
    rule."""
    feature_shape: tuple[int, ...] = ()
    """(C, H, W) of the cached feature maps; () without an encoder."""
    format: int = FORMAT
    """Cache file layout version."""

    def fingerprint(self) -> str:
        import hashlib

        text = json.dumps(asdict(self), sort_keys=True, default=list)
        return hashlib.sha1(text.encode()).hexdigest()[:16]


def settings_for(resolution: int, encoder_path: str | None) -> CacheSettings:
    """The settings of a cache at `resolution` with the encoder at `encoder_path` (or none)."""
    if encoder_path is None:
        return CacheSettings(resolution=int(resolution))
    from navsim.encoder import encoder_feature_shape, encoder_fingerprint

    return CacheSettings(resolution=int(resolution), encoder=encoder_fingerprint(encoder_path),
                         feature_shape=encoder_feature_shape(encoder_path))


def feature_bytes(n_states: int, feature_shape: tuple[int, ...]) -> int:
    """Bytes of the float16 feature maps of `n_states` states."""
    return 2 * int(n_states) * int(np.prod(feature_shape)) if feature_shape else 0


def pooled_vector(feature_map: np.ndarray) -> np.ndarray:
    """The map average-pooled to 2 x 2 cells and flattened: (..., C, G, G) -> (..., C * 4),
    512 values for the default encoder, the size the pre-map navigation model reads."""
    *lead, c, g, _ = feature_map.shape
    h = g // 2
    m = feature_map.reshape(*lead, c, 2, h, 2, h).mean(axis=(-3, -1))
    return m.reshape(*lead, c * 4)


def default_dir(resolution: int) -> Path:
    return truth.nav_cache_dir() / f"views-r{resolution}"


def identity(resolution: int, cache_dir: str | Path | None = None) -> dict[str, str | None]:
    """What a run trained on: the cache's fingerprint and its encoder's (None where the
    cache has no manifest), recorded in a training run's run.json."""
    man = _manifest(Path(cache_dir) if cache_dir else default_dir(resolution)) or {}
    return {"fingerprint": man.get("fingerprint"),
            "encoder": (man.get("settings") or {}).get("encoder")}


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
    encode = _encoder(encoder_path)
    feats = np.zeros((n, *settings.feature_shape), np.float16) if encode else None
    # without --images the views are encoded chunk by chunk and never all held at once
    rgb = np.zeros((n if images else min(n, _CHUNK), res, res, 3), np.uint8)
    offsets, cats = np.zeros(n + 1, np.int64), []
    for lo in range(0, n, _CHUNK):
        hi = min(n, lo + _CHUNK)
        views = rgb[lo:hi] if images else rgb[:hi - lo]
        for k, s in enumerate(range(lo, hi)):
            x, y, yaw, hor = grid.pose(s)
            views[k], seg = world.render(x, y, yaw, hor, res)
            c = visible_categories(seg, world.category_of_item, thr)
            cats.append(c)
            offsets[s + 1] = offsets[s] + len(c)
        if encode:
            feats[lo:hi] = encode(views)
    world.close()
    out = Path(folder) / "scenes" / scene.name
    out.mkdir(parents=True, exist_ok=True)
    arrays = {"transitions": grid.transitions, "xy": grid.xy, "vis_offsets": offsets,
              "vis_categories": np.concatenate(cats) if cats else np.zeros(0, np.int16)}
    truth.precompute_success(room, index)
    for setup, dist in truth.SETUP_DISTANCE.items():
        for target, states in truth.scene_success(room, index, dist).items():
            arrays[f"success{setup}_{target}"] = states
    _save(out / "graph.npz", lambda f: np.savez(f, **arrays))
    if images:
        _save(out / "rgb.npy", lambda f: np.save(f, rgb))
    if feats is not None:
        _save(out / "features.npy", lambda f: np.save(f, feats))
    return {"room_type": room, "index": index, "scene_hash": truth.scene_hash(scene),
            "n_states": n, "seconds": round(time.perf_counter() - t0, 2)}


_CHUNK = 256  # views rendered, then encoded at once


def _encoder(path: str | None):
    """views -> float16 maps with the frozen encoder at `path` (None without one)."""
    if not path:
        return None
    import torch

    from navsim.encoder import encode_images, load_encoder

    torch.set_num_threads(1)  # one build process per core
    model = load_encoder(path)
    return lambda views: encode_images(model, views).astype(np.float16)


def _save(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """`write(fh)` to a binary file that becomes `path` at once (`atomic_write`): a reader,
    a crash or a second builder of the same scene never sees half a file."""

    def to(tmp: Path) -> None:
        with tmp.open("wb") as fh:
            write(fh)

    atomic_write(path, to)


def build_job(args) -> dict:
    """`build_scene(*args)`: a picklable job for a process pool."""
    return build_scene(*args)


def open_for_build(folder: Path, settings: CacheSettings, images: bool, force: bool,
                   encoder_path: str | None = None) -> dict:
    """The manifest to add scenes to; refuses a folder built with other settings."""
    if (encoder_path is not None) != bool(settings.feature_shape):
        raise CacheError("a cache with encoder features needs their shape in its settings, "
                         "and one without none (make them with navsim.cache.settings_for)")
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


def build_jobs(folder: Path, settings: CacheSettings, scenes: list[tuple[str, int]],
               images: bool, encoder_path: str | None, force: bool = False, progress=None):
    """The jobs of a build (arguments of `build_job`, largest scenes first so that a pool
    ends evenly) and `done(entry)`, which records a finished scene in the manifest. A scene
    the manifest already holds, with its files, is kept unless `force`: a build that was
    stopped continues where it stopped."""
    man = open_for_build(folder, settings, images, force, encoder_path)
    if not force:
        scenes = [s for s in scenes if not _is_built(Path(folder), man, scene_name(*s), images,
                                                     encoder_path)]
    size = {s: generate_scene(*s).grid().n_states for s in scenes}
    jobs = [(room, index, settings, Path(folder), images, encoder_path)
            for room, index in sorted(scenes, key=lambda s: -size[s])]

    def done(entry: dict) -> None:
        # re-read before writing: another build may be adding scenes to the same folder
        latest = _manifest(Path(folder)) or man
        if latest.get("fingerprint") == man["fingerprint"]:
            man["scenes"] = {**latest.get("scenes", {}), **man["scenes"]}
        man["scenes"][scene_name(entry["room_type"], entry["index"])] = entry
        write_manifest(Path(folder), man)
        if progress:
            progress(entry)

    return jobs, done, man


def _is_built(folder: Path, man: dict, name: str, images: bool,
              encoder_path: str | None) -> bool:
    files = ["graph.npz", *(["rgb.npy"] if images else []),
             *(["features.npy"] if encoder_path else [])]
    return name in man.get("scenes", {}) and all(
        (folder / "scenes" / name / f).is_file() for f in files)


def build(folder: Path, settings: CacheSettings, scenes: list[tuple[str, int]], images: bool,
          encoder_path: str | None, workers: int, force: bool = False, progress=None) -> dict:
    """Build `scenes` into `folder` with `workers` processes; returns the manifest."""
    jobs, done, man = build_jobs(folder, settings, scenes, images, encoder_path, force,
                                 progress)
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            done(build_job(job))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
            for fut in as_completed([ex.submit(build_job, j) for j in jobs]):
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
                 encoder: str | None = None, features: str = "map"):
        if features not in FEATURE_VIEWS:
            raise ValueError(f"unknown features {features!r}; valid choices: "
                             f"{', '.join(FEATURE_VIEWS)}")
        self.folder = Path(cache_dir) if cache_dir else default_dir(resolution)
        man = _manifest(self.folder)
        if man is None:
            raise CacheError(f"no view cache at {self.folder}; build it with "
                             f"`oih nav cache build --resolution {resolution}`")
        self.manifest = man
        have = man.get("settings", {})
        enc = have.get("encoder", "none")
        shape = tuple(have.get("feature_shape") or ())
        if encoder is not None:
            from navsim.encoder import encoder_feature_shape, encoder_fingerprint

            enc, shape = encoder_fingerprint(encoder), encoder_feature_shape(encoder)
        else:
            path = man.get("encoder_path")
            if path and enc != "none":
                from navsim.encoder import encoder_fingerprint

                if not Path(path).is_file() or encoder_fingerprint(path) != enc:
                    raise CacheError(f"cache {self.folder} was built with encoder {path} "
                                     "which has changed or gone since; rebuild the cache")
        want = CacheSettings(resolution=int(resolution), encoder=enc,
                             feature_shape=shape if enc != "none" else ())
        if man.get("fingerprint") != want.fingerprint():
            raise CacheError(f"cache {self.folder} was built with other settings "
                             f"({_diff(have, json.loads(json.dumps(asdict(want))))}); "
                             "rebuild it or pass the matching options")
        self.has_rgb = bool(man.get("images"))
        self.has_features = enc != "none"
        self.feature_map_shape = want.feature_shape
        """(C, H, W) of the cached maps."""
        self.features = features
        if self.has_features and features == "pooled":
            c, h, w = shape
            if h != w or h % 2:
                raise CacheError(f"pooled features need an even square map, the cache has "
                                 f"{shape}")
            self.feature_shape: tuple[int, ...] = (c * 4,)
        else:
            self.feature_shape = want.feature_shape
        """Shape of the `features` observation."""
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
        if scene.name not in self._scenes:
            key = (str(self.folder.resolve()), self.manifest["fingerprint"], scene.name,
                   entry["scene_hash"])
            # checked once per scene and process (the hash reprs the whole scene): a table
            # in _TABLES was read after its entry's hash matched the generator's scene
            if key not in _TABLES:
                if entry["scene_hash"] != truth.scene_hash(scene):
                    raise CacheError(f"cache entry of {scene.name} is stale (the generator "
                                     "changed); rebuild the cache")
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
            # plain ndarray views of the maps: indexing a np.memmap costs more than the
            # env step itself (its subclass hooks run on every state read)
            if self.has_rgb:
                d["rgb"] = np.load(base / "rgb.npy", mmap_mode="r").view(np.ndarray)
            if self.has_features:
                d["features"] = np.load(base / "features.npy", mmap_mode="r").view(np.ndarray)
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

    def scene_features(self) -> np.ndarray:
        """The loaded scene's float16 (n_states, C, H, W) maps (memory-mapped)."""
        return self._d["features"]

    def success_states(self, target: str, setup: int) -> np.ndarray:
        """The loaded scene's states where Stop succeeds for `target` (sorted)."""
        return self._d[f"success{setup}_{target}"]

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
            obs["features"] = np.asarray(self.raw_features(state), np.float32)
        return obs

    def raw_features(self, state: int) -> np.ndarray:
        """The `features` observation of `state` before its cast to float32: the cached
        float16 map (a view, not to be written), or the pooled vector."""
        f = self._d["features"][state]
        return pooled_vector(f.astype(np.float32)) if self.features == "pooled" else f

    def rgb(self, state: int) -> np.ndarray | None:
        return np.array(self._d["rgb"][state]) if self.has_rgb else None

    def visible(self, state: int) -> tuple[str, ...]:
        return self._d["visible"][state]

    def pose(self, state: int) -> tuple[float, float, float, float]:
        return self._d["poses"][state]

    def close(self) -> None:
        self._scenes.clear()
