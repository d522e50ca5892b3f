"""Fixtures of the driving-world tests."""

import pytest

from sumo_nets import make_env


@pytest.fixture
def env_factory():
    """`make(scenario, **options)` -> a DrivingEnv, closed when the test ends."""
    made = []

    def make(scenario, **kw):
        env = make_env(scenario, **kw)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()
