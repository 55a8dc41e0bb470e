"""``catheter`` is the rig's fixed frame: the root of its TF tree and what viewers follow.

There is no ``world``/``map`` (docs/full_ros.md, "Fixed frame"): every transform the rig
publishes (robot_sim's /tf and /tf_static, the camera's optical frames) and every URDF joint
has ``catheter`` as its root, and the shipped Foxglove layout's 3D panels follow it.
"""

import json
from pathlib import Path
import xml.etree.ElementTree as ET

from clot_ros.rig import frames

ROOT = Path(__file__).resolve().parents[2]


def test_the_urdf_tree_has_catheter_as_its_one_root():
    robot = ET.fromstring((ROOT / 'urdf' / 'clot_rig.urdf').read_text())
    links = {link.get('name') for link in robot.iter('link')}
    children = {joint.find('child').get('link') for joint in robot.iter('joint')}
    assert links - children == {frames.CATHETER_FRAME}


def test_every_published_transform_hangs_off_catheter():
    transforms = [*frames.magnet_base_transforms(0.07),
                  frames.robot_transform((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
                  *(frames.camera_optical_transform(view, 0.0, 0.05)
                    for view in frames.CAMERA_OPTICAL_FRAMES)]
    assert {t.parent for t in transforms} == {frames.CATHETER_FRAME}


def test_the_foxglove_layout_follows_catheter():
    layout = json.loads((ROOT / 'config' / 'foxglove_layout.json').read_text())
    panels = {k: v for k, v in layout['configById'].items() if k.startswith('3D')}
    assert panels
    assert {v.get('followTf') for v in panels.values()} == {frames.CATHETER_FRAME}
