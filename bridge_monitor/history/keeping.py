"""Keeping records: the writer plus the alarm tracker, as the estimator node and ``assess --history`` use them."""

from __future__ import annotations

from .alarm import ALARM_WINDOW, AlarmChange, AlarmTracker, references_of
from .location import is_url, open_writer
from .store import Closing


class History(Closing):
    """A history database being written: each ``keep(record)`` stores the record, decides the alarm of its
    bridge over the recent records (those stored before count too) and stores a state change.

    In a database shared with other writers (PostgreSQL) the recent records are those every writer stored,
    read back before each decision, and the previous state is the last one any writer logged, so the writers
    agree on the alarm and log each change once (two writers deciding the same bridge at the same instant
    may both log it)."""

    def __init__(self, path, baseline=None, window: int = ALARM_WINDOW, keyring=None):
        """``path``: an SQLite file or a ``postgresql://`` URL (``location.open_writer``). ``baseline``: the
        Baseline the records are judged against, None (sines), or a list of them (one
        per bridge of a route). ``keyring`` (``signing.Keyring``): with keys, a record that does not verify
        is refused (InputError) and the stored ones that do not verify are left out of the alarm."""
        baselines = list(baseline) if isinstance(baseline, (list, tuple)) else [baseline]
        self.writer = open_writer(path, keyring)
        self.keyring = keyring
        self.shared = is_url(path)
        try:
            for b in baselines:
                self.writer.add_baseline(b)
            self.tracker = AlarmTracker(self.writer.references() | references_of(*baselines), window)
            for r in self.writer.records():  # prime the windows: a restart does not re-announce a state
                if self._counts(r):
                    self.tracker.update(r)
        except BaseException:
            self.writer.close()
            raise

    def keep(self, record) -> AlarmChange | None:
        """Store the record; the alarm change it causes (None: no change, or the record was stored before)."""
        if not self.writer.append(record):
            return None
        if self.shared:  # what every writer stored before it, and the state last logged by any of them
            b = record.bridge_id
            before = [r for r in self.writer.latest(b, record.exit_ns, self.tracker.window + 1)
                      if r != record and self._counts(r)]
            self.tracker.resume(b, before, self.writer.last_alarm_state(b))
        change = self.tracker.update(record)
        if change is not None:
            self.writer.add_alarm(change)
        return change

    def _counts(self, record) -> bool:
        """Whether a stored record enters the alarm: always without keys, else when it verifies."""
        return not self.keyring or self.keyring.verify(record).genuine

    def close(self) -> None:
        self.writer.close()

