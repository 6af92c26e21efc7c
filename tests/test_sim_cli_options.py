"""``plyteam simulate`` and the batch child it runs share one definition of the simulation options."""

from __future__ import annotations

import argparse
from pathlib import Path

from plyteam.core.cli.commands import simulate
from plyteam.plyteam_addon.sim import batch


def test_every_simulate_option_reaches_the_batch_child_unchanged(tmp_path):
    cli = argparse.ArgumentParser()
    simulate.add_arguments(cli)
    plan = tmp_path / "plan.json"
    args = cli.parse_args(
        [
            str(plan),
            "--out",
            "v.avi",
            "--report",
            "r.json",
            "--blend",
            "s.blend",
            "--engine",
            "cycles",
            "--resolution",
            "320x180",
            "--fps",
            "12",
            "--time-scale",
            "10",
            "--samples",
            "2",
            "--max-plies",
            "3",
            "--frame-start",
            "5",
            "--frame-end",
            "9",
            "--quick",
            "--program",
            "progs",
            "--override",
            "R1=50",
        ]
    )
    cmd = simulate.child_command(args)
    assert cmd[1:3] == ["-m", "plyteam.plyteam_addon.sim.batch"]
    child = argparse.ArgumentParser()
    child.add_argument("plan")
    batch.add_sim_arguments(child)
    child.add_argument("--json", action="store_true")
    got = child.parse_args(cmd[3:])
    for key, value in vars(args).items():
        # how the parent runs the simulation (simulate_jobs; --no-blender replays without a child), not the child's
        if key in ("jobs", "scheduler", "no_blender"):
            assert not hasattr(got, key) and f"--{key.replace('_', '-')}" not in cmd
            continue
        # the child reads the program folder (core.execution.replay_keys): passed as an absolute path
        resolved = {"plan": str(plan.resolve()), "program": str((Path.cwd() / "progs").resolve())}
        assert getattr(got, key) == resolved.get(key, value), key
    assert got.json and got.camera is None  # the batch entry alone also takes a camera location
    opts = batch.options_from(got)
    assert (opts.engine, opts.resolution, opts.fps, opts.max_plies, opts.quick) == (
        "cycles",
        (320, 180),
        12,
        3,
        True,
    )
