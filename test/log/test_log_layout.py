"""The Foxglove layout: valid, every panel placed, and it shows the contract's topics."""

import json
from pathlib import Path

from clot_ros.ros.topics import (
    CAMERA_IMAGE,
    CAMERA_VOLUME,
    CLOT_SHAPE,
    CLOT_VOLUME,
    RIG_MARKERS,
    RIG_TOPIC_TYPES,
)

LAYOUT = Path(__file__).resolve().parents[2] / 'config' / 'foxglove_layout.json'


def _panels(node):
    return [node] if isinstance(node, str) else _panels(node['first']) + _panels(node['second'])


def test_layout_shows_markers_image_and_volume_plot():
    layout = json.loads(LAYOUT.read_text())
    assert sorted(_panels(layout['layout'])) == sorted(layout['configById'])
    panels = layout['configById']
    three_d = next(v for k, v in panels.items() if k.startswith('3D!'))
    assert {RIG_MARKERS, CLOT_SHAPE} <= set(three_d['topics'])
    image = next(v for k, v in panels.items() if k.startswith('Image!'))
    assert image['imageMode']['imageTopic'] == CAMERA_IMAGE
    plotted = {p['value'].rsplit('.', 1)[0] for k, v in panels.items() if k.startswith('Plot!')
               for p in v['paths']}
    assert {CLOT_VOLUME, CAMERA_VOLUME} <= plotted
    assert plotted <= set(RIG_TOPIC_TYPES)
