"""The per-bridge history of assessments (core): store (SQLite, or PostgreSQL by URL), alarm, trend plot.

docs/history.md.
"""

from .alarm import ALARM_WINDOW, AlarmChange, AlarmTracker, alarm_series, evaluate, healthy_macs_of, healthy_speeds_of
from .keeping import History
from .location import is_url, open_reader, open_writer, redact
from .store import SCHEMA_VERSION, HistoryReader, HistoryWriter

__all__ = ["ALARM_WINDOW", "SCHEMA_VERSION", "AlarmChange", "AlarmTracker", "History", "HistoryReader", "HistoryWriter",
           "alarm_series", "evaluate", "healthy_macs_of", "healthy_speeds_of", "is_url", "open_reader", "open_writer",
           "redact"]
