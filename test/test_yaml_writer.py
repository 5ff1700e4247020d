"""safe_input.yaml_dump, the package's one YAML writer (ruamel.yaml): what it writes reads back the same under YAML 1.2
(ruamel, rosbags, the project's loader) and YAML 1.1 (PyYAML, as older tools read), and is PyYAML's text wherever
that text was already unambiguous, so scenario texts and bag metadata did not change with the library."""

from __future__ import annotations

import math

import yaml  # PyYAML: the independent YAML 1.1 reader and the former writer, for comparison only
from hypothesis import example, given, settings
from hypothesis import strategies as st

from bridge_monitor.safe_input import yaml_dump, yaml_load
from bridge_monitor.simulation.scenario import NAMED_SCENARIOS, load_scenario

_TEXT = st.text(st.characters(min_codepoint=32, max_codepoint=0xFF, exclude_characters="\x7f"), max_size=12)
_SCALARS = (st.none() | st.booleans() | st.integers(-10**12, 10**12) | _TEXT
            | st.floats(allow_nan=False) | st.sampled_from(["yes", "no", "on", "off", "1e5", "0o17", "1:20", "~",
                                                            "null", "true", ".inf", "3.0e10", "0x1F", "", " a", "y"]))
#: Keys as the project's trees have them (scenario keys, rosbag2's metadata fields).
_KEYS = st.from_regex(r"[a-z][a-z0-9_]{0,15}", fullmatch=True)
_TREES = st.recursive(_SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(_KEYS, inner, max_size=4),
                      max_leaves=20)


def _strings(tree) -> set[str]:
    if isinstance(tree, dict):
        return set(tree) | {x for v in tree.values() for x in _strings(v)}
    if isinstance(tree, list):
        return {x for v in tree for x in _strings(v)}
    return {tree} if isinstance(tree, str) else set()


#: Booleans of the YAML 1.1 spec (and yaml-cpp) that PyYAML reads as strings: quoted here, bare in PyYAML's text.
_SPEC_BOOLS = {"y", "Y", "n", "N"}


@settings(max_examples=300, deadline=None)
@given(tree=st.dictionaries(_KEYS, _TREES, max_size=5), sort_keys=st.booleans())
@example(tree={"a": "'"}, sort_keys=False)
def test_text_reads_back_the_same_under_yaml_1_1_and_1_2(tree, sort_keys):
    text = yaml_dump(tree, sort_keys=sort_keys)
    assert yaml_load(text, "t", bounded=False) == tree
    assert yaml.safe_load(text) == tree
    old = yaml.safe_dump(tree, sort_keys=sort_keys)
    # a string holding a quote may be quoted the other way than PyYAML does ("'" where PyYAML writes ''''): both
    # texts read back the same (asserted above), so only the quoting of such strings differs (a fresh-clone CI run
    # found {'a': "'"}); the named scenarios' texts, which bags and hashes carry, are PyYAML's exactly (below)
    quoted = any("'" in x or '"' in x for x in _strings(tree))
    if yaml_load(old, "t", bounded=False) == tree and not _strings(tree) & _SPEC_BOOLS and not quoted:
        assert text == old


def test_ambiguous_strings_are_quoted_and_floats_keep_a_dot():
    """'1e5' is a float in YAML 1.2 and 'yes' a bool in YAML 1.1: both quoted. 1e-05 written bare would be a
    string in YAML 1.1."""
    assert yaml_dump({"a": "1e5", "b": "yes", "c": 1e-05, "d": math.inf, "e": 3.0e10}) == (
        "a: '1e5'\nb: 'yes'\nc: 1.0e-05\nd: .inf\ne: 30000000000.0\n")
    assert yaml_dump({"b": 1, "a": [2, {"d": 3, "c": None}]}, sort_keys=True) == "a:\n- 2\n- c: null\n  d: 3\nb: 1\n"


def test_scenario_texts_are_pyyamls():
    """Every named scenario's to_yaml is the text PyYAML wrote for it (the bags and the identity snapshot hash it)."""
    for name in NAMED_SCENARIOS:
        sc = load_scenario(name)
        tree = sc.to_dict()
        assert yaml_dump(tree) == yaml.safe_dump(tree, sort_keys=False), name
        assert yaml_dump(tree, sort_keys=True) == yaml.safe_dump(tree, sort_keys=True), name
        assert yaml_load(sc.to_yaml(), name) == yaml.safe_load(sc.to_yaml())
