"""The shipped Foxglove layout (config/foxglove_layout.json) names only channels the dashboard's Foxglove
server has, and every panel it places is configured."""

from __future__ import annotations

import json
import re
from pathlib import Path

from bridge_monitor.dashboard.foxglove_bridge import SCHEMAS, alarm_message, mac_message

LAYOUT = Path(__file__).resolve().parents[2] / "config" / "foxglove_layout.json"


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def test_layout_topics_are_the_servers_channels_and_fields():
    layout = json.loads(LAYOUT.read_text())
    assert sorted(_leaves(layout["layout"])) == sorted(layout["configById"])
    paths = re.findall(r'"(?:value|topicPath)": "(/[a-z_/]+)', LAYOUT.read_text())
    assert set(paths) <= set(SCHEMAS), set(paths) - set(SCHEMAS)
    for value in re.findall(r'"value": "(/[a-z_/]+)\.([a-z_]+)', LAYOUT.read_text()):
        assert value[1] in SCHEMAS[value[0]]["properties"], value


def test_messages_have_their_schemas_fields():
    assert set(alarm_message({"b": {"state": "deviates"}})) == set(SCHEMAS["/bridge_monitor/alarm"]["properties"])
    from support.records import make_record

    assert set(mac_message(make_record())) == set(SCHEMAS["/bridge_monitor/mac"]["properties"])

    record = make_record().to_dict()
    assessment = SCHEMAS["/bridge_monitor/assessment"]["properties"]
    assert set(assessment) <= set(record) and {"f1_hz", "speed_mps", "band_share"} <= set(assessment)
