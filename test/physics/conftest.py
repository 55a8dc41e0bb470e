"""Shared fixtures of the physics tests (the default configuration, loaded once)."""

import pytest

from clot_ros.physics.config import load_rig_config


@pytest.fixture(scope='session')
def config():
    return load_rig_config()
