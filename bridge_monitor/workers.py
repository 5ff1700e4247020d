"""How many worker processes the batch commands (study, design, baseline build) start by default.

A module of its own so that a command can ask without importing the studies.
"""

from __future__ import annotations

import os


def default_jobs() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1
