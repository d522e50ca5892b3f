"""The driving world: SUMO road networks, scenarios and the PettingZoo env over libsumo."""

from sumo_nets.build import build_network, list_networks
from sumo_nets.scenarios import SCENARIOS, get_spec, load_geometry

__all__ = ["SCENARIOS", "build_network", "get_spec", "list_networks", "load_geometry", "make_env",
           "resolve_config"]


def make_env(scenario: str, render_mode: str | None = None, **options):
    """Return the PettingZoo ParallelEnv of `scenario` (`sumo_nets.env.DrivingEnv`);
    `options` are `sumo_nets.config.DriveConfig` fields."""
    from sumo_nets.env import DrivingEnv

    return DrivingEnv(scenario, render_mode=render_mode, **options)


def resolve_config(scenario: str, **options):
    """The `DriveConfig` ``make_env(scenario, **options)`` runs with, defaults resolved."""
    from sumo_nets.env import resolve_config as resolve

    return resolve(scenario, **options)
