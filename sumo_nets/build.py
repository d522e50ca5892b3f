"""Build the road networks from their plain-XML sources with netconvert, into a cache.

A built network lives in ``<cache>/nets/<name>-<digest>/<name>.net.xml``; the digest covers
the source files, the netconvert options and netconvert's version, so editing a source (or
upgrading SUMO) builds a new network instead of silently reusing a stale one.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
from functools import lru_cache
from pathlib import Path

from reports.records import atomic_write, cache_root

SOURCES = Path(__file__).resolve().parent / "sources"
NETCONVERT_OPTIONS = (
    "--no-turnarounds", "true",
    "--offset.disable-normalization", "true",
    "--default.lanewidth", "3.5",
    "--junctions.corner-detail", "5",
    "--junctions.internal-link-detail", "8",
)
_KINDS = {"net.nod.xml": "--node-files", "net.edg.xml": "--edge-files",
          "net.con.xml": "--connection-files"}


class NetworkError(ValueError):
    """Unknown network name or a failed build."""


def list_networks() -> list[str]:
    return sorted(p.name for p in SOURCES.iterdir() if (p / "net.edg.xml").is_file())


def _source_dir(name: str) -> Path:
    if name not in list_networks():
        raise NetworkError(f"unknown network {name!r}; valid choices: "
                           f"{', '.join(list_networks())}")
    return SOURCES / name


def sumo_tool(name: str) -> str:
    """Path of a SUMO binary (netconvert, sumo): the eclipse-sumo wheel's, else PATH's."""
    try:
        import sumo  # the eclipse-sumo wheel

        exe = Path(sumo.SUMO_HOME) / "bin" / name
        if exe.exists():
            return str(exe)
    except ImportError:
        pass
    exe = shutil.which(name)
    if exe is None:
        raise NetworkError(f"{name} not found: install eclipse-sumo (pip install eclipse-sumo)")
    return exe


def netconvert_binary() -> str:
    return sumo_tool("netconvert")


@lru_cache(maxsize=1)
def _netconvert_version() -> str:
    res = subprocess.run([netconvert_binary(), "--version"], capture_output=True, text=True,
                         check=False)
    return res.stdout.splitlines()[0] if res.stdout else "unknown"


def source_digest(name: str) -> str:
    src = _source_dir(name)
    h = hashlib.sha256()
    for fname in sorted(_KINDS):
        f = src / fname
        if f.is_file():
            h.update(fname.encode())
            h.update(f.read_bytes())
    h.update(" ".join(NETCONVERT_OPTIONS).encode())
    h.update(_netconvert_version().encode())
    return h.hexdigest()[:16]


def _complete(net_file: Path) -> bool:
    """A cached network that was cut short (full disk, killed copy) is rebuilt, not used."""
    try:
        with net_file.open("rb") as fh:
            fh.seek(max(net_file.stat().st_size - 64, 0))
            return b"</net>" in fh.read()
    except OSError:
        return False


def build_network(name: str, *, force: bool = False) -> Path:
    """Return the path of the built ``.net.xml`` for `name`, building it if needed."""
    src = _source_dir(name)
    out_dir = cache_root() / "nets" / f"{name}-{source_digest(name)}"
    out = out_dir / f"{name}.net.xml"
    if out.is_file() and not force and _complete(out):
        return out
    out_dir.mkdir(parents=True, exist_ok=True)
    args = [netconvert_binary()]
    for fname, flag in _KINDS.items():
        if (src / fname).is_file():
            args += [flag, str(src / fname)]
    # Build into a temp file and rename: parallel workers may build the same network.
    def run_netconvert(tmp: Path) -> None:
        res = subprocess.run([*args, *NETCONVERT_OPTIONS, "--output-file", str(tmp)],
                             capture_output=True, text=True, check=False)
        if res.returncode != 0:
            last = (res.stderr or res.stdout).strip().splitlines()[-1:] or ["no output"]
            raise NetworkError(f"netconvert failed for {name}: {last[0]}")

    atomic_write(out, run_netconvert)
    return out
