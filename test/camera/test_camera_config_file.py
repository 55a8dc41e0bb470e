"""config/camera.yaml holds the camera's defaults; a broken copy is refused naming the key."""

from pathlib import Path

import pytest

from clot_ros.camera import config
from clot_ros.physics.config import ConfigError

SHIPPED = config.default_camera_config_path()


def test_shipped_file_gives_the_defaults():
    config.check_camera_config_file(SHIPPED)
    assert config.CameraConfig().frame_rate_hz == 10.0
    assert isinstance(config.CameraConfig().width_px, int)
    assert config.EstimatorConfig().method == 'optical_depth'


@pytest.mark.parametrize('old, new, named', [
    ('  frame_rate_hz: 10.0', '  frame_rat_hz: 10.0', 'camera.frame_rate_hz: missing'),
    ('  rim_px: 2 ', '  rim_px: two ', 'estimator.rim_px: expected int'),
    ('  seed: 0 ', '  seed: 0\n  sead: 1 ', 'camera.sead: unknown key'),
    ('estimator:', 'estimater:', 'estimater: unknown section'),
])
def test_broken_file_is_refused_in_one_line_naming_the_key(tmp_path: Path, old, new, named):
    text = SHIPPED.read_text()
    assert old in text
    broken = tmp_path / 'camera.yaml'
    broken.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=named) as info:
        config.check_camera_config_file(broken)
    assert '\n' not in str(info.value)
