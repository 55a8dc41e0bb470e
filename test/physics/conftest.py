"""Shared fixtures of the physics tests (the configurations, loaded once).

``config`` is the default (config/rig.yaml: the paper's clot-contact model);
``mechanisms_config`` the overlay config/rig_mechanisms.yaml (physics v2: contact nodes and
fretting wear, ``clot.contact_model: mechanisms``); ``experiment_config`` the overlay
config/rig_experiment.yaml (physics v3: the mechanisms with the rubbing-film closure,
calibrated on the experiment's 40-minute trials).
"""

from pathlib import Path

import pytest

from clot_ros.physics.config import default_config_path, load_rig_config

MECHANISMS_FILE_NAME = 'rig_mechanisms.yaml'
EXPERIMENT_FILE_NAME = 'rig_experiment.yaml'


def mechanisms_config_path() -> Path:
    return default_config_path().parent / MECHANISMS_FILE_NAME


@pytest.fixture(scope='session')
def config():
    return load_rig_config()


@pytest.fixture(scope='session')
def mechanisms_config():
    return load_rig_config(mechanisms_config_path())


@pytest.fixture(scope='session')
def experiment_config():
    return load_rig_config(default_config_path().parent / EXPERIMENT_FILE_NAME)
