"""config/camera.yaml holds the camera's defaults; a broken copy is refused naming the key."""

from pathlib import Path

import pytest

from clot_ros.camera import config
from clot_ros.schema import ConfigError

SHIPPED = config.default_camera_config_path()


def test_shipped_file_gives_the_defaults():
    camera, estimator = config.load_camera_config(SHIPPED)
    assert camera.frame_rate_hz == 10.0 == config.default_camera_config().frame_rate_hz
    assert isinstance(camera.width_px, int)
    assert estimator.method == 'optical_depth'
    assert camera.robot.tail_length_m == 2.2e-3  # from config/rig.yaml


def test_the_file_is_read_on_demand_not_at_import(tmp_path: Path):
    """A broken camera.yaml elsewhere does not stop the package from importing."""
    broken = tmp_path / 'camera.yaml'
    broken.write_text('camera: [')
    with pytest.raises(ConfigError, match='not valid YAML'):
        config.load_camera_config(broken)


@pytest.mark.parametrize('old, new, named', [
    ('  frame_rate_hz: 10.0', '  frame_rat_hz: 10.0', 'camera.frame_rate_hz: missing'),
    ('  rim_px: 2 ', '  rim_px: two ', 'estimator.rim_px must be an integer'),
    ('  frame_rate_hz: 10.0', '  frame_rate_hz: 0.0',
     'camera.frame_rate_hz = 0.0 is out of range'),
    ('  seed: 0 ', '  seed: 0\n  sead: 1 ', 'camera.sead: unknown key'),
    ('estimator:', 'estimater:', 'estimater: unknown section'),
])
def test_broken_file_is_refused_in_one_line_naming_the_key(tmp_path: Path, old, new, named):
    text = SHIPPED.read_text()
    assert old in text
    broken = tmp_path / 'camera.yaml'
    broken.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=named) as info:
        config.load_camera_config(broken)
    assert '\n' not in str(info.value)
