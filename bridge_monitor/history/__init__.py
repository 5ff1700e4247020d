"""The per-bridge history of assessments (core): store (SQLite, or PostgreSQL by URL), alarm, trend plot.

docs/history.md.
"""

from .alarm import ALARM_WINDOW, AlarmChange, AlarmTracker, Reference, alarm_series, evaluate, references_of
from .keeping import History
from .location import is_url, open_reader, open_writer, redact
from .store import SCHEMA_VERSION, HistoryReader, HistoryWriter

__all__ = ["ALARM_WINDOW", "SCHEMA_VERSION", "AlarmChange", "AlarmTracker", "History", "HistoryReader", "HistoryWriter",
           "Reference", "alarm_series", "evaluate", "is_url", "open_reader", "open_writer", "redact", "references_of"]
