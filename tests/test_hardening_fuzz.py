"""Bounded fuzz run (hypothesis) of every entry point: hostile plybooks, cells, plans and CLI options.

Each example runs the real CLI in-process; the only acceptable outcomes are ``accepted`` and ``refused``
(one line, exit 2, no output left). The long run with counts per outcome is benchmarks/bench_fuzz.py.
"""

from __future__ import annotations

import pytest
from fuzz_inputs import (
    DEFECTS,
    OPTION_VALUES,
    OPTIONS,
    base_plybook,
    cell_case,
    make_plan,
    mutations,
    options_case,
    plan_case,
    plybook_case,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plyteam.core.synthetic.books import cell_document

FAST = settings(
    max_examples=60,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _ok(result: tuple[str, str, float]) -> None:
    outcome, err, _wall = result
    assert outcome not in DEFECTS, f"{outcome}: {err}"


@pytest.mark.slow
@FAST
@given(changes=mutations(base_plybook()))
def test_fuzzed_plybooks(tmp_path, changes):
    _ok(plybook_case(tmp_path / "b", changes))


@pytest.mark.slow
@FAST
@given(changes=mutations(cell_document(4000.0)))
def test_fuzzed_cells(tmp_path, changes):
    _ok(cell_case(tmp_path / "b", changes))


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzzplan") / "b"
    return folder, make_plan(folder)


def _plan_mutations():
    """Mutations over the places of a real plan's tree (made once, at collection)."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory(prefix="plyteam-fuzz-") as d:
        return mutations(make_plan(Path(d) / "b"))


@pytest.mark.slow
@FAST
@given(changes=_plan_mutations())
def test_fuzzed_plans(plan, changes):
    folder, doc = plan
    _ok(plan_case(folder, doc, changes))


@pytest.mark.slow
@FAST
@given(command=st.sampled_from(sorted(OPTIONS)), data=st.data())
def test_fuzzed_options(tmp_path, command, data):
    flags = data.draw(
        st.lists(st.tuples(st.sampled_from(OPTIONS[command]), OPTION_VALUES), min_size=1, max_size=3)
    )
    _ok(options_case(tmp_path / "b", command, flags))


def _key_paths(doc, prefix=()):
    """Every path to a key of an object in ``doc`` (names in a name -> object map included)."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield (*prefix, k)
            yield from _key_paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:2]):
            yield from _key_paths(v, (*prefix, i))


MAPS = ("gripper_types", "materials")  # their keys are names other places refer to, not fields


@pytest.mark.parametrize("which", ["cell", "plybook"])
def test_every_misspelled_key_is_refused(tmp_path, which):
    """Each key of the base cell and plybook upper-cased in turn (the fuzzer's misspelling): refused in one
    line, naming the unknown key and the key meant (a renamed gripper type or material is a new name: refused
    only where a gripper or ply refers to the old one)."""
    from fuzz_inputs import _MISSPELL

    base = cell_document(4000.0) if which == "cell" else base_plybook()
    case = cell_case if which == "cell" else plybook_case
    paths = list(_key_paths(base))
    assert len(paths) > 20
    for k, path in enumerate(paths):
        outcome, err, _wall = case(tmp_path / f"b{k}", [(path, _MISSPELL)])
        if len(path) >= 2 and path[-2] in MAPS:  # a renamed name: fine unless something refers to it
            assert outcome in ("refused", "accepted"), (path, outcome, err)
            continue
        assert outcome == "refused" and f"did you mean '{path[-1]}'?" in err, (path, outcome, err)
