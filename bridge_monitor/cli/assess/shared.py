"""What every form of ``assess`` shares: thresholds, pairing, the report, recorded-record checks, the store."""


from __future__ import annotations

from pathlib import Path

from bridge_monitor.cli.common import print_json, warn
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.estimation.assessment import DEFAULT_THRESHOLD

# The estimation code (scipy.optimize, scipy.stats) is imported where it is used, not to print --help.


def threshold(args, baseline) -> tuple[float, str]:
    """(threshold, where it came from: 'threshold option' | 'baseline' | 'default')."""
    if args.threshold is not None:
        return args.threshold, "threshold option"
    if baseline is not None and baseline.threshold is not None:
        return baseline.threshold, "baseline"
    return DEFAULT_THRESHOLD, "default"


def pairing(args, baseline) -> str:
    """--pairing, else a learned baseline's (its MAC distribution holds for that pairing only), else index."""
    learned = (baseline.info or {}).get("pairing") if baseline is not None else None
    if args.pairing is not None and learned is not None and args.pairing != learned:
        raise BridgeMonitorError(f"baseline {baseline.source} was learned with --pairing {learned}, "
                                 f"not {args.pairing}: its MAC distribution does not apply")
    return args.pairing or learned or "index"




def report(a) -> str:
    if not a.valid:
        return f"pass {a.sequence}: INVALID: {a.reason}"
    lines = [
        f"pass {a.sequence}: {a.state} (mac_mean {a.mac_mean:.4f}, threshold {a.threshold:g}, baseline {a.baseline})"
        f"{outside(a)}",
        "  per-mode MAC: " + ", ".join(f"{m:.4f}" for m in a.mac),
        "  fixed points [m]: " + ", ".join(f"{x:g}" for x in a.positions_m),
    ]
    for i, s in enumerate(a.mode_shapes, start=1):
        lines.append(f"  mode {i}: " + ", ".join(f"{v:+.4f}" for v in s))
    lines.append("  singular values: " + ", ".join(f"{v:.3e}" for v in a.singular_values))
    if frequency_text(a):  # the frequency method (estimation/frequency_method.py)
        lines.append("  first natural frequency" + frequency_text(a)[1:])
        if not a.frequency.get("used"):
            lines.append(f"  frequency not used: {a.frequency['reason']}")
    lines.append(f"  condition number of N(t_k): max {a.condition_number['max']:.1f}, "
                 f"median {a.condition_number['median']:.1f}")
    if a.correlation_degree is not None:
        lines.append(f"  correlation degree F (Eq. 41): {a.correlation_degree:.4f}")
    w = a.window
    lines.append(f"  window t_a..t_b: {w['t_a']:.3f}..{w['t_b']:.3f} s ({w['samples']} samples), "
                 f"tau {w['tau_s'] * 1e3:.1f} ms")
    if "clock_offsets_s" in w:  # vehicle_spacing_m set: each clock against vehicle 1's (estimation/clocks.py)
        offsets = ", ".join(f"{x * 1e3:+.3f}" for x in w["clock_offsets_s"])
        lines.append(f"  clock offsets against vehicle 1 [ms]: {offsets}")
    if "drift_model" in w:  # a method with its own Eq. 7 setting (field: field.drift_model)
        limit = f", velocity limit {w['drift_velocity_limit']:g} m/s" if w["drift_model"] == "vehicle_clocks" else ""
        lines.append(f"  drift removal (Eq. 7): {w['drift_model']}{limit} ({w.get('method', a.method)}'s own setting)")
    return "\n".join(lines)


def brief(a) -> str:
    if not a.valid:
        return f"pass {a.sequence}: INVALID: {a.reason}"
    return f"pass {a.sequence}: {a.state} (mac_mean {a.mac_mean:.4f}{frequency_text(a)}){outside(a)}"


def frequency_text(a) -> str:
    """For the ``frequency`` method's passes: ``, f1 X Hz`` and, when the frequency judged the pass, its p-value
    against the healthy f1 and the f1 it deviates above (other methods' lines stay as they were: their f1
    is in the JSON)."""
    if a.frequency is None or not a.frequencies_hz:
        return ""
    f = a.frequency or {}
    if not f.get("used"):
        return f", f1 {a.frequencies_hz[0]:.3f} Hz"
    head = f", f1 {f['f1_hz']:.3f} Hz: p {f['p_value']:.3g} against {f['healthy_passes']} healthy f1"
    if f.get("undetermined"):
        return f"{head} ({f['undetermined']})"
    return f"{head} (a pass deviates above {f['upper_hz']:.3f} Hz: p <= {f['level']:.3g})"


def outside(a) -> str:
    """``: <reason>`` for a pass outside its baseline's conditions, else nothing."""
    return f": {a.reason}" if a.outside_conditions else ""


def baseline_line(baseline, threshold: float, source: str) -> str:
    if baseline is None:
        return f"baseline sine, threshold {threshold:g} ({source})"
    text = f"baseline {baseline.source} (id {baseline.id})"
    if baseline.threshold is None:
        return f"{text}, threshold {threshold:g} ({source})"
    if source == "baseline":
        return (f"{text}, threshold {threshold:.4f} learned at false alarm {baseline.false_alarm:g} "
                f"from {len(baseline.healthy_macs)} healthy passes")
    return (f"{text}, threshold {threshold:g} given by --threshold "
            f"(the baseline's learned {baseline.threshold:.4f} is not used)")


def summarise(results, baseline, threshold: float) -> dict:
    """The decision over passes: Mann-Whitney against a learned baseline's healthy MACs, else summarise()."""
    from bridge_monitor.estimation.decision import decide_against
    from bridge_monitor.estimation.statistics import summarise

    if baseline is not None and baseline.healthy_macs is not None:
        return decide_against(results, baseline).to_dict() | {
            "threshold": threshold, "baseline": baseline.source, "baseline_id": baseline.id}
    return summarise(results, threshold).to_dict()


def summary_line(s: dict) -> str:
    from bridge_monitor.estimation.decision import FREQUENCY_TEST_NAME, SHARE_TEST_NAME

    mean = "n/a" if s["mean"] is None else f"{s['mean']:.4f}"
    share = s.get("test") == SHARE_TEST_NAME
    freq = s.get("test") == FREQUENCY_TEST_NAME
    what = "mean energy share" if share else "mean f1 [Hz]" if freq else "mean MAC"
    head = f"{s['n']} valid passes ({s['n_invalid']} invalid): {what} {mean}, state {s['state']}"
    if "p_value" not in s:
        conf = "n/a" if s["confidence"] is None else f"{s['confidence']:.3f}"
        return f"{head} (confidence {conf})"
    outside = f"\n  {s['reason']}" if s.get("reason") else ""
    reference = f"\n  reference: {s['reference']}" if s.get("reference") else ""
    if s["p_value"] is None:
        why = "no valid pass" if not outside else "no pass to judge" if s["n"] == 0 else "no comparable reference"
        return f"{head} ({why}){outside}{reference}"
    further = str(s["further_passes"])
    if s["further_passes"] is None:
        change = "share rise" if share else "f1 change" if freq else "MAC shortfall"
        further = (f"none: no {change} to detect" if s["effect"] <= 0.5
                   else "unreachable against this many healthy passes")
    effect = ("P(new share > healthy)" if share else "P(new farther out than healthy)" if freq
              else "P(new < healthy)")
    return (f"{head}\n  {s['test']}: p = {s['p_value']:.4g} against {s['reference_n']} healthy passes, "
            f"effect {effect} = {s['effect']:.3f}; power {s['power_at_minimal_effect']:.2f} against "
            f"{s['minimal_effect']:g}; further passes for power {s['power']:g}: {further}{outside}{reference}")


def pass_dict(a, baseline, source: str, record) -> dict:
    """The Assessment's JSON plus the record's fields (the shared ones have the same values)."""
    return a.to_dict() | {"baseline_id": baseline.id if baseline is not None else None,
                          "threshold_source": source} | record.to_dict()


def with_recorded(entry: dict, checked: dict | None) -> dict:
    """An assess --json entry with what the bag recorded for its crossing (when the bag has records)."""
    return entry if checked is None else entry | {"recorded": checked}


def output(args, results, baseline, threshold: float, source: str, records, checks) -> None:
    multi = args.passes is not None or len(results) > 1
    summary = summarise(results, baseline, threshold) if multi else None
    if args.json:
        entries = [with_recorded(pass_dict(a, baseline, source, r), c)
                   for a, r, c in zip(results, records, checks, strict=True)]
        if not multi:
            print_json(entries[0])
        else:
            print_json({"passes" if args.passes is not None else "assessments": entries, "summary": summary})
        return
    if baseline is not None or source != "default":  # plain runs print what they printed before
        print(baseline_line(baseline, threshold, source))
    for a, c in zip(results, checks, strict=True):
        print(brief(a) if args.passes is not None else report(a))
        if c is not None:
            print(f"  {c['text']}")
    if summary is not None:
        print(summary_line(summary))


def source_name(args) -> str:
    """What the passes came from, for the plot's title: the scenario (and method) or the bag names."""
    method = f", method {args.method}" if args.method != "paper" else ""
    if args.simulate:
        return f"scenario {args.scenario}{method}"
    names = [Path(b).name for b in args.bags]
    return (", ".join(names[:2]) + (f" (+{len(names) - 2})" if len(names) > 2 else "")) + method


def signing_key(args):
    """The --signing-key's Key (None: records unsigned)."""
    from bridge_monitor.records.signing import load_key

    return load_key(args.signing_key) if args.signing_key else None


def check_recorded(paths, records: list, keyring) -> list:
    """Per record, what the bags at ``paths`` recorded for its crossing (``recorded.check``)."""
    from bridge_monitor.assessing.recorded import Recorded, check

    found = Recorded()
    for p in paths:
        found.add_bag(p)
    for line in found.unreadable:
        warn(f"recorded assessment unreadable: {line}")
    return [check(r, found, keyring) for r in records]


def fail_on_recorded(checks: list, as_json: bool) -> int:
    """2 (with one error line unless JSON was printed) when a recorded record is not genuine or differs."""
    from bridge_monitor.assessing.recorded import problems

    bad = problems(checks)
    if not bad:
        return 0
    if as_json:
        return 2
    raise BridgeMonitorError(f"{len(bad)} recorded record(s) not genuine or not the recomputed result: {bad[0]}")


def store(path, records, baseline, key=None) -> None:
    """Keep ``records`` in the history at ``path`` (each record carries its f1 and speed for the alarm)."""
    from bridge_monitor.history import History
    from bridge_monitor.records.signing import Keyring

    with History(path, baseline, keyring=Keyring([key] if key is not None else [])) as history:
        for r in records:
            history.keep(r)
