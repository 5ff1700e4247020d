"""One name per setting: ``assess --history`` is the nodes' ``history`` parameter; the former ``--store`` still
works, with one deprecation line."""

from __future__ import annotations

from bridge_monitor.cli import build_parser


def test_history_is_the_name_and_store_a_deprecated_alias(capsys):
    parser = build_parser()
    assert parser.parse_args(["assess", "b", "--history", "h.sqlite"]).store == "h.sqlite"
    assert capsys.readouterr().err == ""
    assert parser.parse_args(["assess", "b", "--store", "old.sqlite"]).store == "old.sqlite"
    assert capsys.readouterr().err == ("bridge-monitor: warning: --store is deprecated: it is now --history (same "
                                       "meaning; the old name will go)\n")
