"""Count a study's set-membership LPs and simulations: `bridge-monitor ARGS` run in this process.

    /usr/bin/time -v .venv/bin/python bench/study_work.py study detection --quick --jobs 1 --out DIR
    PYTHONPATH=TREE .venv/bin/python bench/study_work.py ...   # the code of another tree (a `git archive`)

Counts every set-membership LP (``scipy.optimize.milp``, one per position fit with the default solver;
``linprog`` in a tree before the LP took ranged rows) and every ``simulate`` call, and prints them to stderr at
the end. Only with ``--jobs 1``: a worker process's calls are not counted. The path is not changed here, so
PYTHONPATH chooses the code measured.
"""

import sys

import scipy.optimize

import bridge_monitor.simulation as simulation
from bridge_monitor.cli import main

counts = {"lp": 0, "simulate": 0}
_linprog, _milp, _simulate = scipy.optimize.linprog, scipy.optimize.milp, simulation.simulate


def linprog(*a, **k):
    counts["lp"] += 1
    return _linprog(*a, **k)


def milp(*a, **k):
    counts["lp"] += 1
    return _milp(*a, **k)


def simulate(*a, **k):
    counts["simulate"] += 1
    return _simulate(*a, **k)


scipy.optimize.linprog, scipy.optimize.milp, simulation.simulate = linprog, milp, simulate
code = main(sys.argv[1:])
print(f"counts: {counts}", file=sys.stderr)
sys.exit(code)
