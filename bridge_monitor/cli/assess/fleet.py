"""``bridge-monitor assess BAG... --jobs N | --dask ADDRESS``: many bags, in a process pool or on a dask cluster.

The work is ``bridge_monitor.assessing.fleet``'s; this shell builds its spec from the options, skips the bags a
``--history`` history holds already (resume), writes the history (the run's only writer; other runs may write a
PostgreSQL history at the same time), draws
a progress bar on a terminal and prints the results per bag and bridge. docs/fleet.md.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from typing import TYPE_CHECKING

from bridge_monitor.cli.assess import shared as A
from bridge_monitor.cli.common import print_json
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.records.record import bridge_name
from bridge_monitor.records.signing import sign

if TYPE_CHECKING:
    from bridge_monitor.assessing import fleet

# bridge_monitor.assessing.fleet (process pools, the estimator) is imported where it is used: `assess --help` needs only
# add_arguments.

#: Options that make no sense over many bags.
_NOT_WITH_FLEET = (("simulate", "--simulate"), ("passes", "--passes"), ("save_baseline", "--save-baseline"),
                   ("plot", "--plot"), ("verify_key", "--verify-key"))


def add_arguments(p) -> None:
    p.add_argument("--jobs", type=int, metavar="N",
                   help="assess the bags in N worker processes (1: in this process); with --history, bags stored "
                        "before are skipped (docs/fleet.md)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="assess the bags on the dask.distributed cluster whose scheduler is at ADDRESS "
                        "(e.g. tcp://10.0.0.5:8786); the workers must see the bag paths")


def wanted(args) -> bool:
    return args.jobs is not None or args.dask is not None


def check_args(args) -> None:
    for attr, flag in _NOT_WITH_FLEET:
        if getattr(args, attr):
            raise BridgeMonitorError(f"{flag} is not used with --jobs or --dask")
    for attr, flag in (("temperature", "--temperature"), ("truck_mass", "--truck-mass")):
        if getattr(args, attr, None) is not None:  # the fleet checks each pass's measured speed only
            raise BridgeMonitorError(f"{flag} is not used with --jobs or --dask")
    if args.jobs is not None and args.dask is not None:
        raise BridgeMonitorError("give either --jobs or --dask, not both")
    if args.jobs is not None and args.jobs < 1:
        raise BridgeMonitorError(f"--jobs must be a positive integer, got {args.jobs}")
    if not args.bags:
        raise BridgeMonitorError("--jobs and --dask need one or more BAG paths (bags or folders of bags)")


def _setup(args, bridge_id, baseline_path, modes=None) -> fleet.BridgeSetup:
    from bridge_monitor.assessing import fleet
    from bridge_monitor.estimation.baseline import load_baseline

    baseline = load_baseline(baseline_path) if baseline_path else None
    threshold, _ = A.threshold(args, baseline)
    return fleet.BridgeSetup(bridge_id, baseline, threshold, A.pairing(args, baseline), modes)


def build_spec(args) -> fleet.FleetSpec:
    """The FleetSpec of the options: the route's bridges with their baselines, or the bags' own bridge."""
    from bridge_monitor.assessing import fleet

    if not args.route:
        return fleet.FleetSpec(args.method, (_setup(args, None, args.baseline),), args.bridge_id,
                               estimation=_estimation(args))
    from bridge_monitor.cli.route_bags import parse_frames
    from bridge_monitor.rosbag_io.reader import parse_topic_map
    from bridge_monitor.route import load_route

    route = load_route(args.route)
    bridges = tuple(_setup(args, b.id, b.baseline, b.modes) for b in route.bridges)
    return fleet.FleetSpec(args.method, bridges, args.bridge_id, route, args.vehicles,
                           tuple(sorted(parse_topic_map(args.topic_map).items())),
                           tuple(sorted(parse_frames(args.frame).items())), estimation=_estimation(args))


def _estimation(args) -> tuple:
    """The other estimator settings given (--estimation, --estimation-file), as sorted (field, value) pairs."""
    return tuple(sorted(getattr(args, "estimation_values", {}).items()))


def _client(address: str):
    from bridge_monitor.assessing import fleet

    try:
        from distributed import Client
    except ImportError:
        raise BridgeMonitorError("--dask needs the dask and distributed packages") from None
    try:
        return Client(address, timeout=10, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise BridgeMonitorError(f"--dask {address}: cannot reach the scheduler ({fleet._one_line(exc)})") from None


def _bar(total: int):
    """Finished bags on stderr when it is a terminal (sized by shutil: a bare pty reports no size)."""
    import shutil

    from tqdm import tqdm

    size = shutil.get_terminal_size()
    return tqdm(total=total, desc="bags", unit="bag", file=sys.stderr, leave=False,
                disable=not sys.stderr.isatty(), ncols=size.columns, nrows=size.lines)


class _Run:
    """One fleet run: the bags, what the store holds, the results in bag order."""

    def __init__(self, args, spec: fleet.FleetSpec):
        from bridge_monitor.assessing import fleet

        self.args, self.spec = args, spec
        self.paths = fleet.expand_bags(args.bags)
        self.identity = {p: fleet.bag_identity(p) for p in self.paths} if args.store else {}
        self.results: dict[str, fleet.BagResult | None] = {}
        self.seconds = 0.0
        self.key = A.signing_key(args)  # None: records unsigned

    def run(self, history) -> None:
        from bridge_monitor.assessing import fleet

        settings = self.spec.settings_key()
        stored = history.writer.stored_bags(settings) if history is not None else set()
        todo = [p for p in self.paths if self.identity.get(p) not in stored]  # no identity: never skipped
        self.results = {p: None for p in self.paths}  # None: skipped
        client = _client(self.args.dask) if self.args.dask else None
        sent = [os.path.abspath(p) for p in todo] if client is not None else todo  # workers' cwd is not ours
        t0 = time.perf_counter()
        try:
            with _bar(len(todo)) as bar:
                done = fleet.assess_bags(sent, self.spec, jobs=self.args.jobs or 1, client=client,
                                         on_done=lambda _r: bar.update(1))
                for p, r in zip(todo, done, strict=True):
                    self._keep(p, r, history, settings)
        finally:
            if client is not None:
                client.close()
        self.seconds = time.perf_counter() - t0

    @property
    def totals(self) -> fleet.FleetTotals:
        from bridge_monitor.assessing import fleet

        return fleet.FleetTotals.of(self.results.values(), self.seconds)

    def _keep(self, path: str, r: fleet.BagResult, history, settings: str) -> None:
        if self.key is not None and r.ok:  # signed here, in the one process that holds the key
            r = dataclasses.replace(r, records=tuple(sign(x, self.key) for x in r.records))
        self.results[path] = r
        for w in r.warnings:
            A.warn(w)
        if history is None or not r.ok:
            return
        for rec in r.records:
            history.keep(rec)
        if self.identity.get(path):
            history.writer.mark_bag(self.identity[path], settings, path, len(r.records))


def _bridge_ids(spec: fleet.FleetSpec, r: fleet.BagResult) -> list[str]:
    if spec.route is not None:
        return [b.id for b in spec.route.bridges]
    ids = [x.bridge_id for x in r.records] + [x.bridge_id for x in r.refused]
    return list(dict.fromkeys(ids))


def _bag_json(path: str, r, run: _Run) -> dict:
    head = {"bag": path, "identity": run.identity.get(path)}
    if r is None:
        return head | {"status": "skipped", "reason": "its records are in the store", "bridges": []}
    if not r.ok:
        return head | {"status": "failed", "reason": r.error, "bridges": []}
    bridges = [{"id": b, "assessments": [x.to_dict() for x in r.records if x.bridge_id == b],
                "refused": [{"crossing": x.sequence, "reason": x.reason} for x in r.refused if x.bridge_id == b]}
               for b in _bridge_ids(run.spec, r)]
    return head | {"status": "assessed", "reason": None, "warnings": list(r.warnings), "seconds": r.seconds,
                   "bridges": bridges}


def _record_line(x) -> str:
    if not x.valid:
        return f"pass {x.sequence}: INVALID: {x.reason}"
    return f"pass {x.sequence}: {x.state} (mac_mean {x.mac_mean:.4f}, threshold {x.threshold:g}, baseline {x.baseline})"


def _print_bag(path: str, r, run: _Run) -> None:
    if r is None:
        from bridge_monitor.history.location import redact

        print(f"bag {path}: skipped (its records are in {redact(run.args.store)})")
        return
    if not r.ok:
        print(f"bag {path}: FAILED: {r.error}")
        return
    n = len(r.records)
    print(f"bag {path}: {n} pass{'' if n == 1 else 'es'}")
    for b in _bridge_ids(run.spec, r):
        print(f"  {bridge_name(b)}")
        for x in (x for x in r.records if x.bridge_id == b):
            print(f"    {_record_line(x)}")
        for x in (x for x in r.refused if x.bridge_id == b):
            print(f"    pass {x.sequence}: REFUSED: {x.reason}")


def _summary_line(t: fleet.FleetTotals) -> str:
    rate = "n/a" if t.passes_per_second is None else f"{t.passes_per_second:.2f}"
    return (f"{t.bags} bags: {t.assessed} assessed, {t.skipped} skipped (stored before), {t.failed} failed; "
            f"{t.passes} passes ({t.invalid} invalid, {t.refused} refused) in {t.seconds:.1f} s: {rate} passes/s")


def _output(run: _Run) -> None:
    if run.args.json:
        print_json({"bags": [_bag_json(p, r, run) for p, r in run.results.items()],
                    "summary": run.totals.to_dict()})
        return
    for p, r in run.results.items():
        _print_bag(p, r, run)
    print(_summary_line(run.totals))


def run(args) -> int:
    check_args(args)
    spec = build_spec(args)
    job = _Run(args, spec)
    if args.store:
        from bridge_monitor.history import History
        from bridge_monitor.records.signing import Keyring

        keyring = Keyring([job.key] if job.key is not None else [])
        with History(args.store, [b.baseline for b in spec.bridges], keyring=keyring) as history:
            job.run(history)
    else:
        job.run(None)
    _output(job)
    t = job.totals
    if t.failed or t.invalid:
        what = f"{t.failed} of {t.bags} bags failed" if t.failed else f"{t.invalid} of {t.passes} passes invalid"
        first = t.failures[0] if t.failures else next(
            f"{p}: pass {x.sequence}: {x.reason}" for p, r in job.results.items() if r is not None
            for x in r.records if not x.valid)
        raise BridgeMonitorError(f"{what} (first: {first})")  # after the output: exit 2
    return 0
