"""The driving world: SUMO road networks, scenarios and the PettingZoo env over libsumo."""

from sumo_nets.build import build_network, list_networks
from sumo_nets.scenarios import SCENARIOS, get_spec, load_geometry

__all__ = ["SCENARIOS", "build_network", "get_spec", "list_networks", "load_geometry", "make_env"]


def make_env(scenario: str, **options):
    """Return the PettingZoo ParallelEnv of `scenario`; see `sumo_nets.env.DriveConfig`."""
    from sumo_nets.env import DrivingEnv

    return DrivingEnv(scenario, **options)
