"""The shipped RViz2 config and Foxglove layout: wired to the topics the
nodes publish, with QoS a subscriber of those publishers can match."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from lttconvoy_ros.recording import schema

CONFIG = Path(__file__).resolve().parents[1] / 'config'
FLEET_MARKERS = f'/{schema.MARKERS}'


def test_the_rviz_config_shows_the_fleet_markers_and_the_target_in_the_world_frame():
    config = yaml.safe_load((CONFIG / 'lttconvoy.rviz').read_text())
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == schema.WORLD_FRAME
    displays = {d['Class']: d for d in manager['Displays']}
    markers = displays['rviz_default_plugins/MarkerArray']
    # The convoy node publishes its markers reliably: a reliable subscriber matches.
    assert markers['Topic']['Value'] == FLEET_MARKERS and markers['Enabled']
    assert markers['Topic']['Reliability Policy'] == 'Reliable'
    target = displays['rviz_default_plugins/Pose']
    # The target sources publish best effort (sensor data): only a best-effort subscriber matches.
    assert target['Topic']['Value'] == schema.TARGET_POSE_TOPIC
    assert target['Topic']['Reliability Policy'] == 'Best Effort'
    assert manager['Views']['Current']['Class'] == 'rviz_default_plugins/TopDownOrtho'


def panel_ids(layout: object) -> list[str]:
    if isinstance(layout, str):
        return [layout]
    assert isinstance(layout, dict)
    return panel_ids(layout['first']) + panel_ids(layout['second'])


def test_the_foxglove_layout_shows_the_fleet_markers_the_target_and_the_diagnostics():
    layout = json.loads((CONFIG / 'lttconvoy_foxglove_layout.json').read_text())
    panels = layout['configById']
    assert sorted(panel_ids(layout['layout'])) == sorted(panels)
    scene = panels['3D!convoy']
    assert scene['followTf'] == schema.WORLD_FRAME
    assert scene['topics'][FLEET_MARKERS]['visible'] and scene['topics'][schema.TARGET_POSE_TOPIC]['visible']
    assert panels['DiagnosticSummary!fleet']['topicToRender'] == schema.DIAGNOSTICS_TOPIC
    assert panels['RawMessages!target']['topicPath'] == schema.TARGET_POSE_TOPIC
