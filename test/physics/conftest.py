"""Shared fixtures of the physics tests (the configurations, loaded once).

``config`` is the default (config/rig.yaml: physics v3's experiment model, the mechanisms with
the rubbing-film closure, calibrated on the experiment's 40-minute trials);
``experiment_config`` the same model through config/rig_experiment.yaml, its name as an
overlay; ``paper_config`` the overlay config/rig_paper.yaml (the paper's own tail-tip model,
``clot.contact_model: paper``); ``mechanisms_config`` the overlay config/rig_mechanisms.yaml
(physics v2: contact nodes and fretting wear with the closure off).
"""

from pathlib import Path

import pytest

from clot_ros.physics.config import default_config_path, load_rig_config

MECHANISMS_FILE_NAME = 'rig_mechanisms.yaml'
EXPERIMENT_FILE_NAME = 'rig_experiment.yaml'
PAPER_FILE_NAME = 'rig_paper.yaml'


def mechanisms_config_path() -> Path:
    return default_config_path().parent / MECHANISMS_FILE_NAME


@pytest.fixture(scope='session')
def config():
    return load_rig_config()


@pytest.fixture(scope='session')
def paper_config():
    return load_rig_config(default_config_path().parent / PAPER_FILE_NAME)


@pytest.fixture(scope='session')
def mechanisms_config():
    return load_rig_config(mechanisms_config_path())


@pytest.fixture(scope='session')
def experiment_config():
    return load_rig_config(default_config_path().parent / EXPERIMENT_FILE_NAME)
