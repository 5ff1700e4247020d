"""The fuzz corpus (fuzz/corpus/<target>/: seeds from real inputs and every input the fuzzer found)
replayed through its target under the fuzzing contract: a result or a one-line BridgeMonitorError,
never another exception, at most 5 s per input, at most 1 GB of memory.

All files run in one subprocess (fuzz/replay.py, no atheris needed); its address space is capped
at 4 GiB so that a runaway input fails the test instead of the machine, and the 1 GB contract is
checked on its peak RSS."""

import json
import resource
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from fuzz.targets import CORPUS, TARGETS  # noqa: E402

PER_INPUT_S = 5.0
RSS_LIMIT_MB = 1024
CORPUS_LIMIT_BYTES = 600_000  # the corpus stays small: seeds are decimated, crash inputs minimised


def _cap_address_space():
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))


@pytest.fixture(scope="module")
def replayed():
    files = sum(1 for t in TARGETS for _ in (CORPUS / t).glob("*"))
    proc = subprocess.run([sys.executable, str(ROOT / "fuzz" / "replay.py")], capture_output=True, text=True,
                          cwd=ROOT, timeout=60 + PER_INPUT_S * files, preexec_fn=_cap_address_space)
    lines = [json.loads(x) for x in proc.stdout.splitlines() if x.startswith("{")]
    assert lines and "peak_rss_mb" in lines[-1], proc.stderr[-2000:]
    return lines[:-1], lines[-1]["peak_rss_mb"]


def test_every_target_has_a_corpus_and_the_corpus_is_small():
    sizes = {t: [f.stat().st_size for f in (CORPUS / t).glob("*")] for t in TARGETS}
    assert all(sizes.values()), [t for t, s in sizes.items() if not s]
    assert sum(map(sum, sizes.values())) < CORPUS_LIMIT_BYTES
    assert sorted(p.name for p in CORPUS.iterdir()) == sorted(TARGETS)  # no corpus of an unknown target


@pytest.mark.parametrize("target", list(TARGETS))
def test_corpus_replays_within_the_contract(replayed, target):
    lines, _ = replayed
    mine = [x for x in lines if x["target"] == target]
    assert len(mine) == len(list((CORPUS / target).glob("*")))
    crashes = [(x["file"], x["crash"]) for x in mine if "crash" in x]
    assert not crashes
    slow = [(x["file"], x["seconds"]) for x in mine if x["seconds"] > PER_INPUT_S]
    assert not slow
    # the real seeds decode (an input that only ever gives errors would not exercise the decoder)
    seeds = [x for x in mine if x["file"].startswith("seed-")]
    assert any(x["outcome"] == "result" for x in seeds), seeds


def test_replay_stays_below_one_gigabyte(replayed):
    _, peak = replayed
    assert peak < RSS_LIMIT_MB
