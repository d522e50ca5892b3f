"""`oih nets list | build | show`: the road networks."""

from __future__ import annotations

from pathlib import Path

import typer

from cli.errors import choice

app = typer.Typer(no_args_is_help=True, help="Road networks: list, build with netconvert, draw.")


@app.command("list")
def list_() -> None:
    """List the networks and what they are."""
    from sumo_nets import SCENARIOS, list_networks

    for name in list_networks():
        spec = SCENARIOS.get(name)
        extra = f"{spec.num_agents} agents: {spec.description}" if spec else ""
        typer.echo(f"{name:16s} {extra}")


@app.command("build")
def build(names: list[str] = typer.Argument(None, help="networks (default: all)"),
          force: bool = typer.Option(False, help="rebuild even if cached")) -> None:
    """Build networks with netconvert (cached; rebuilt when a source changes); print paths."""
    from sumo_nets import build_network, list_networks

    for name in names or list_networks():
        choice(name, list_networks(), "network")
        typer.echo(f"{name}: {build_network(name, force=force)}")


@app.command("show")
def show(name: str = typer.Argument(..., help="network name"),
         out: Path = typer.Option(Path("net.png"), help="output image (.png, .pdf, .svg)")) -> None:
    """Draw a network from its shapes, with spawn points and destinations marked."""
    from reports.maps import draw_network
    from sumo_nets import list_networks, load_geometry

    choice(name, list_networks(), "network")
    geo = load_geometry(name)
    draw_network(geo.lane_shapes, out, junctions=geo.junction_shapes,
                 spawn_xy=[s.xy for s in geo.slots],
                 destinations=geo.destination_xy, title=name)
    typer.echo(f"wrote {out}")
