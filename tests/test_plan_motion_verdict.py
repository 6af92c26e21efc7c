"""A plan says whether its robots' motion was checked: in its JSON (``checks.motion``, schema-checked)
and on the console; only a motion check that ran and ended clean makes it ``verified``."""

from __future__ import annotations

from pathlib import Path

from plyteam.core.cli.commands.plan import summary_lines
from plyteam.core.model.plan import load_plan, validate
from plyteam.core.planning.random_instance import random_instance
from plyteam.core.planning.run import plan_instance


def _plan(tmp_path: Path, **kw) -> dict:
    doc = plan_instance(random_instance(5, 3), approach="traditional", out=tmp_path / "plan.json", **kw)
    validate(load_plan(tmp_path / "plan.json"))  # the written file passes the schema, checks.motion included
    return doc


def test_a_plan_without_the_motion_check_says_not_verified(tmp_path):
    doc = _plan(tmp_path)
    assert doc["checks"]["motion"] == {
        "verified": False,
        "outcome": "not run",
        "collisions": None,
        "reason": "not asked for (--no-verify)",
    }
    assert any(line.startswith("motion       NOT VERIFIED") for line in summary_lines(doc))


def test_a_clean_motion_check_makes_the_plan_verified(tmp_path):
    def clean(doc: dict, _path: Path) -> dict:
        return {"collisions": [], "self_contacts": [], "sample_s": 0.2}

    doc = _plan(tmp_path, verify=True, verify_check=clean)
    assert doc["checks"]["motion"] == {"verified": True, "outcome": "clean", "collisions": 0}
    assert not any(line.startswith("motion ") for line in summary_lines(doc))


def test_a_motion_check_that_never_ends_clean_leaves_the_plan_not_verified(tmp_path):
    def always(doc: dict, _path: Path) -> dict:  # the robots meet whatever the timing
        t = doc["actions"][0]["start_s"]
        return {"collisions": [{"between": ["R1", "tool"], "time_s": [t, t]}], "sample_s": 0.2}

    doc = _plan(tmp_path, verify=True, verify_check=always, verify_iterations=1)
    motion = doc["checks"]["motion"]
    assert motion["verified"] is False and motion["outcome"] != "clean" and motion["collisions"] >= 1
    assert any("NOT VERIFIED: the motion check ended" in line for line in summary_lines(doc))
