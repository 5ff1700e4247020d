"""One name per setting: ``assess --history`` is the nodes' ``history`` parameter and ``--vehicle-count`` the sync
node's ``vehicle_count``; the former ``--store`` and ``--vehicles`` still work, with one deprecation line."""

from __future__ import annotations

from bridge_monitor.cli import build_parser


def test_history_is_the_name_and_store_a_deprecated_alias(capsys):
    parser = build_parser()
    assert parser.parse_args(["assess", "b", "--history", "h.sqlite"]).store == "h.sqlite"
    assert capsys.readouterr().err == ""
    assert parser.parse_args(["assess", "b", "--store", "old.sqlite"]).store == "old.sqlite"
    assert capsys.readouterr().err == ("bridge-monitor: warning: --store is deprecated: it is now --history (same "
                                       "meaning; the old name will go)\n")


def test_vehicle_count_is_the_name_and_vehicles_a_deprecated_alias(capsys):
    parser = build_parser()
    assert parser.parse_args(["assess", "b", "--route", "r", "--vehicle-count", "4"]).vehicles == 4
    assert capsys.readouterr().err == ""
    assert parser.parse_args(["baseline", "build", "b", "--route", "r", "--vehicles", "5"]).vehicles == 5
    assert "--vehicles is deprecated: it is now --vehicle-count" in capsys.readouterr().err
