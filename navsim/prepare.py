"""`oih nav prepare`: the house world from nothing, in one command, on every core.

Stages (each timed in the result):

1. **views**: labelled views of the training scenes and held-out views of the val scenes
   (`navsim.perception.sample_labelled_views`), one scene per process;
2. **encoder**: trained in this process on all cores (`navsim.perception.fit`), scored on
   the val views, saved;
3. **caches and prior**: every scene of every split of the chosen rooms rendered, encoded
   and written to the cache (`navsim.cache.build_scene`), and the co-location prior
   (`navsim.prior.build_prior`), all as jobs of one process pool, largest scenes first.

Rendering every state once at 128 px is the floor of the whole: 396,768 states for the
four room types, at 140-157 PyBullet renders per second per core (21-24 minutes of
two cores).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

from navsim.cache import CacheError, build_job, build_jobs, default_dir, feature_bytes, settings_for
from navsim.catalog import ROOM_TYPES, SPLITS
from navsim.encoder import default_encoder_path
from navsim.perception import PerceptionConfig, train_encoder
from navsim.prior import PriorConfig, build_prior
from navsim.truth import nav_cache_dir


@dataclass
class PrepareConfig:
    """What `oih nav prepare` builds."""

    rooms: tuple[str, ...] = ROOM_TYPES
    """Room types whose encoder views and caches are made (the prior always counts all)."""
    resolution: int = 128
    """Cache (and encoder training view) resolution (px)."""
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    """How the encoder is trained (its rooms are `rooms`)."""
    prior: PriorConfig = field(default_factory=PriorConfig)
    """How the prior is built."""
    workers: int = 0
    """Processes (0: one per core)."""
    cache_dir: str | None = None
    """Cache folder (default under the oih cache)."""
    encoder_out: str | None = None
    """Encoder file (default under the oih cache)."""
    prior_out: str | None = None
    """Prior file (default under the oih cache)."""
    scenes: dict[str, tuple[int, ...]] = field(
        default_factory=lambda: {s: tuple(r) for s, r in SPLITS.items()})
    """Scene indices cached per split (the encoder's own are in `perception`)."""
    images: bool = False
    """Also store the RGB views in the cache."""
    force: bool = False
    """Rebuild scenes the cache already holds; wipe a cache built with other settings."""


def _prior_job(args) -> dict:
    cfg, out = args
    return build_prior(cfg, Path(out))


def prepare(cfg: PrepareConfig, progress=None) -> dict:
    """Run the three stages; `progress(stage, done, total)` follows each. Returns the
    encoder's figures, the prior's edges, the cache's size and the stage seconds."""
    workers = cfg.workers or os.cpu_count() or 1
    pcfg = PerceptionConfig(**{**asdict(cfg.perception), "rooms": cfg.rooms,
                               "render_resolution": cfg.resolution, "workers": workers})
    enc_out = Path(cfg.encoder_out or default_encoder_path())
    prior_out = Path(cfg.prior_out or nav_cache_dir() / "prior.npz")
    folder = Path(cfg.cache_dir or default_dir(cfg.resolution))
    if (folder / "manifest.json").is_file() and not cfg.force:
        raise CacheError(f"a cache exists at {folder}; the new encoder would make it stale: "
                         "pass --force to rebuild it, or another --cache-dir")
    enc_out.parent.mkdir(parents=True, exist_ok=True)
    prior_out.parent.mkdir(parents=True, exist_ok=True)
    seconds: dict[str, float] = {}

    t0 = time.perf_counter()
    result = train_encoder(pcfg, enc_out, progress)
    seconds["views"] = result["seconds"]["render"]
    seconds["encoder"] = result["seconds"]["train"] + result["seconds"]["evaluate"]

    t2 = time.perf_counter()
    settings = settings_for(cfg.resolution, str(enc_out))
    scenes = [(r, i) for r in cfg.rooms for s in ("train", "val", "test")
              for i in cfg.scenes[s]]
    jobs, done, _ = build_jobs(folder, settings, scenes, cfg.images, str(enc_out), cfg.force)
    states = 0
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
        prior = ex.submit(_prior_job, (cfg.prior, str(prior_out)))
        futs = [ex.submit(build_job, j) for j in jobs]
        for n, fut in enumerate(as_completed(futs), 1):
            entry = fut.result()
            done(entry)
            states += entry["n_states"]
            if progress:
                progress("cache every split (scenes) + prior", n, len(jobs))
        prior_result = prior.result()
    seconds["caches_and_prior"] = time.perf_counter() - t2
    seconds["total"] = time.perf_counter() - t0
    return {"encoder": result, "encoder_path": str(enc_out), "prior": prior_result,
            "cache_dir": str(folder), "states": states, "scenes": len(jobs),
            "feature_bytes": feature_bytes(states, settings.feature_shape),
            "feature_shape": list(settings.feature_shape), "workers": workers,
            "seconds": {k: round(v, 1) for k, v in seconds.items()}}
