"""The per-bridge history of assessments (core, stdlib sqlite3): store, alarm, trend plot. docs/history.md."""

from .alarm import ALARM_WINDOW, AlarmChange, AlarmTracker, alarm_series, evaluate, healthy_macs_of
from .keeping import History
from .store import SCHEMA_VERSION, HistoryReader, HistoryWriter

__all__ = ["ALARM_WINDOW", "SCHEMA_VERSION", "AlarmChange", "AlarmTracker", "History", "HistoryReader", "HistoryWriter",
           "alarm_series", "evaluate", "healthy_macs_of"]
