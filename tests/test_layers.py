"""The package layering of docs/architecture.md, read from the source: imports run
downward only, and no import circle exists, not even one hidden in a function-local
import."""

import ast
from fnmatch import fnmatch
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("reports", "sumo_nets", "navsim", "algos", "cli")
# What each package may import of the project's own modules (fnmatch patterns):
# reports.records is the base; algos sees of the worlds their public API only.
WORLD_API = {"sumo_nets", "sumo_nets.config", "sumo_nets.observe", "sumo_nets.render",
             "navsim", "navsim.catalog", "navsim.env", "navsim.grid", "navsim.rollout",
             "navsim.truth"}
ALLOWED = {
    "sumo_nets": {"sumo_nets", "sumo_nets.*", "reports.records"},
    "navsim": {"navsim", "navsim.*", "reports.records"},
    "algos": {"algos", "algos.*", "reports.records", *WORLD_API},
    "reports": {"reports", "reports.*", "sumo_nets.lanes"},  # lane geometry: maps = frames
    "cli": {"*"},
}
CORE = {"algos", "algos.ppo", "algos.gae", "algos.policy", "algos.copo", "algos.mine",
        "algos.nepo", "algos.checkpoint", "algos.roofline", "algos.tanh"}
# the families stand on the core and their own world, never on each other
FAMILY = {"algos.drive": {"algos.drive", "algos.drive.*", "sumo_nets", "sumo_nets.*"},
          "algos.nav": {"algos.nav", "algos.nav.*", "navsim", "navsim.*"}}


def _allowed(name: str) -> set[str]:
    top = name.split(".")[0]
    if top != "algos":
        return ALLOWED[top]
    family = next((f for f in FAMILY if name == f or name.startswith(f + ".")), None)
    if family is None:  # the world-free core
        return CORE | {"reports.records"}
    own = FAMILY[family]
    return CORE | {"reports.records"} | {a for a in WORLD_API if any(fnmatch(a, o) for o in own)} \
        | {o for o in own if o.startswith("algos")}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path, top_only: bool) -> set[str]:
    """Project modules `name` imports (module level only when `top_only`)."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_only else list(ast.walk(tree))
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            # `from pkg import sub` imports the submodule; `from mod import name`, the module
            subs = {f"{node.module}.{a.name}" for a in node.names} & MODULES.keys()
            found |= subs if len(subs) == len(node.names) else subs | {node.module}
    return {m for m in found if m in MODULES and m != name}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_run_downward(name):
    allowed = _allowed(name)
    for target in _imports(name, MODULES[name], top_only=False):
        assert any(fnmatch(target, a) for a in allowed), f"{name} imports {target}"


def test_no_import_circle_even_through_function_local_imports():
    # function-local imports count: one that only dodges a circle is still a circle
    graph = {m: _imports(m, p, top_only=False) for m, p in MODULES.items()}
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                pytest.fail("import circle: " + " -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
