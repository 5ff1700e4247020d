"""Coverage-guided fuzzing of the decoders and loaders with atheris (libFuzzer); see docs/reliability.md.

    .venv/bin/python fuzz/run.py [--seconds 60] [TARGET ...]     # every target, one after the other
    .venv/bin/python fuzz/run.py --one TARGET [libFuzzer args]   # one target in this process

Each target runs in its own process for ``--seconds`` with ``-timeout=5`` (an input that takes
longer is a crash) and ``-rss_limit_mb=1024``, starting from fuzz/corpus/<target>/; new inputs go
to build/fuzz/<target>/corpus/ (not the repo), crashes to build/fuzz/<target>/crash-*. Prints one
line per target (runs, executions/s, coverage, peak RSS) and exits 1 when a target crashed.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build" / "fuzz"
CORPUS = ROOT / "fuzz" / "corpus"
LIMITS = ["-timeout=5", "-rss_limit_mb=1024"]
#: Longest generated input of the text loaders (libFuzzer's default, 4096 bytes here, cannot hold the
#: 4301-digit integer or the 1000-deep nesting that broke them); the binary targets keep the default.
TEXT_MAX_LEN = {"scenario": 65536, "route": 65536, "baseline": 65536, "bag_metadata": 65536}
#: libFuzzer dictionaries (tokens the mutator inserts) of the text loaders.
DICTS = {"scenario": "yaml", "route": "yaml", "bag_metadata": "yaml", "baseline": "json"}
#: Packages whose code is instrumented for coverage (numpy and scipy are not: slow, and not ours).
INSTRUMENTED = ["bridge_monitor", "rosbags", "ruamel", "yaml", "fuzz"]
_STATS = re.compile(r"#(\d+)\s+(?:DONE|pulse|NEW|REDUCE|INITED)\s+cov: (\d+) ft: (\d+) corp: (\d+)/\S+.*?"
                    r"exec/s: (\d+) rss: (\d+)Mb")


def fuzz_one(name: str, libfuzzer_args: list[str]) -> None:
    """Run libFuzzer on target ``name`` in this process (does not return)."""
    try:
        import atheris
    except ImportError:
        sys.exit("fuzz: atheris is not installed (it needs CPython 3.11-3.13; make venv installs it)")
    import numpy  # noqa: F401  imported uninstrumented
    import scipy.linalg  # noqa: F401

    sys.path.insert(0, str(ROOT))
    with atheris.instrument_imports(include=INSTRUMENTED):
        from fuzz import targets
    if name not in targets.TARGETS:
        sys.exit(f"fuzz: unknown target {name!r} (known: {', '.join(targets.TARGETS)})")
    atheris.Setup([sys.argv[0], *libfuzzer_args], lambda data: targets.check(name, data))
    atheris.Fuzz()


def run_target(name: str, seconds: int) -> tuple[int, str]:
    """-> (libFuzzer's exit code, summary line) of one bounded run of target ``name``."""
    out = BUILD / name
    (out / "corpus").mkdir(parents=True, exist_ok=True)
    extra = [f"-max_len={TEXT_MAX_LEN[name]}", f"-dict={ROOT / 'fuzz' / 'dict' / DICTS[name]}.dict"] \
        if name in TEXT_MAX_LEN else []
    cmd = [sys.executable, __file__, "--one", name, f"-max_total_time={seconds}", *LIMITS, *extra,
           f"-artifact_prefix={out}/", "-print_final_stats=1", str(out / "corpus"), str(CORPUS / name)]
    with open(out / "log.txt", "w") as log:
        rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT).returncode
    text = (out / "log.txt").read_text(errors="replace")
    stats = _STATS.findall(text)
    if not stats:
        return rc, f"{name}: no statistics (see {out / 'log.txt'})"
    runs, cov, ft, corp, eps, rss = stats[-1]
    crashes = sorted(p.name for p in out.glob("crash-*")) + sorted(p.name for p in out.glob("timeout-*")) \
        + sorted(p.name for p in out.glob("oom-*"))
    state = "ok" if rc == 0 else f"FAILED (exit {rc}): {', '.join(crashes) or 'see ' + str(out / 'log.txt')}"
    return rc, (f"{name:13s} runs {int(runs):>9,d}  exec/s {int(eps):>6,d}  cov {cov:>5s}  ft {ft:>6s}  "
                f"corpus {corp:>5s}  rss {rss:>4s} MB  {state}")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--one"]:
        if len(argv) < 2:
            sys.exit("fuzz: --one needs a target name")
        fuzz_one(argv[1], argv[2:])
    sys.path.insert(0, str(ROOT))
    from fuzz.targets import TARGETS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=60, help="fuzzing time per target (default 60)")
    ap.add_argument("targets", nargs="*", choices=[[], *TARGETS], metavar="TARGET",
                    help=f"targets to run (default: all: {', '.join(TARGETS)})")
    args = ap.parse_args(argv)
    failed = 0
    for name in args.targets or list(TARGETS):
        rc, line = run_target(name, args.seconds)
        print(line, flush=True)
        failed |= rc != 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
