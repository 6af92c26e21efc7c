"""The simulation options have one definition (core.model.sim_options): the CLI, the batch child, the
pipeline's check and the panel all read it, so their defaults and ranges cannot drift apart."""

from __future__ import annotations

import argparse
from dataclasses import fields

import pytest
from plyteam.core.base.errors import InputError
from plyteam.core.cli.commands import simulate
from plyteam.core.model import sim_options
from plyteam.core.model.sim_options import OPTIONS, RenderEngine, SimOptions


def _cli(batch: bool = False) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    p.add_argument("plan")
    simulate.add_sim_options(p, batch=batch)
    return p


def test_the_command_lines_defaults_are_the_dataclasss():
    assert sim_options.from_args(_cli().parse_args(["p.json"])) == SimOptions()
    assert sim_options.from_args(_cli(batch=True).parse_args(["p.json"])) == SimOptions()


def test_every_option_reaches_the_child_with_its_value_and_unit():
    given = [
        "p.json",
        *("--engine", "cycles", "--resolution", "320x200", "--fps", "12", "--time-scale", "7.5"),
        *("--samples", "3", "--max-plies", "4", "--frame-start", "2", "--frame-end", "90", "--quick"),
        "--few-plies",
        *("--ply-resolution-mm", "25", "--settle-s", "2.5", "--cloth-step-ms", "5", "--workers", "3"),
    ]
    args = _cli().parse_args(given)
    child = _cli(batch=True).parse_args(["p.json", *sim_options.child_argv(args)])
    got = sim_options.from_args(child)
    assert got == SimOptions(
        engine=RenderEngine.CYCLES,
        resolution=(320, 200),
        fps=12,
        time_scale=7.5,
        samples=3,
        max_plies=4,
        frame_start=2,
        frame_end=90,
        quick=True,
        few_plies=True,
        ply_resolution_mm=25.0,
        settle_s=2.5,
        step_s=0.005,  # --cloth-step-ms is milliseconds, the field seconds
        workers=3,
    )
    # every option but the batch child's own was set above: none is left out of the child's argv
    assert {o.flag for o in OPTIONS if not o.batch_only} <= set(given)


@pytest.mark.parametrize(
    "change, flag",
    [
        ({"fps": 0}, "--fps"),
        ({"fps": 241}, "--fps"),
        ({"time_scale": float("nan")}, "--time-scale"),
        ({"step_s": 0.0001}, "--cloth-step-ms"),
        ({"settle_s": -1.0}, "--settle-s"),
        ({"resolution": (8, 360)}, "--resolution"),
        ({"workers": 0}, "--workers"),
        ({"ply_resolution_mm": 1.0}, "--ply-resolution-mm"),
        ({"engine": "eevee"}, "--engine"),
    ],
)
def test_the_pipelines_check_uses_the_same_ranges(change, flag):
    with pytest.raises(InputError, match=f"^{flag} "):
        sim_options.check(SimOptions(**change))


def test_the_check_accepts_the_defaults_and_the_range_ends():
    sim_options.check(SimOptions())
    sim_options.check(SimOptions(fps=240, step_s=0.0005, settle_s=0.0, resolution=(16, 8192)))


def test_every_option_names_a_field_and_every_bounded_option_has_both_ends():
    names = {f.name for f in fields(SimOptions)}
    for o in OPTIONS:
        assert o.field in names
        if o.kind in (int, float) and o.parse is None:
            assert o.lo is not None and o.hi is not None and o.lo < o.hi, o.flag


@pytest.mark.bpy
def test_the_panel_takes_its_defaults_and_bounds_from_the_definition():
    pytest.importorskip("bpy")
    from plyteam.ui import properties

    # the annotations are text (from __future__ import annotations); Blender evaluates them as here
    props = {k: eval(v, vars(properties)) for k, v in properties.PlyteamSettings.__annotations__.items()}
    d = SimOptions()
    kw = {name: props[name].keywords for name in ("fps", "time_scale", "samples", "resolution_x", "quick")}
    assert kw["fps"]["default"] == d.fps and (kw["fps"]["min"], kw["fps"]["max"]) == (1, 240)
    assert kw["time_scale"]["default"] == d.time_scale and kw["time_scale"]["min"] == 0.01
    assert kw["samples"]["default"] == d.samples and kw["samples"]["max"] == 4096
    assert kw["resolution_x"]["default"] == d.resolution[0] and kw["resolution_x"]["min"] == 16
    assert kw["quick"]["default"] is d.quick
    assert props["render_engine"].keywords["default"] == RenderEngine.WORKBENCH.value


def test_options_held_as_a_dataclass_start_the_same_child():
    given = SimOptions(
        engine=RenderEngine.CYCLES,
        resolution=(320, 200),
        fps=12,
        max_plies=2,
        quick=True,
        step_s=0.005,
        camera_location=(1.0, -2.5, 3.0),
        robots_only=True,
    )
    child = _cli(batch=True).parse_args(["p.json", *sim_options.argv_of(given)])
    assert sim_options.from_args(child) == given


def test_quick_is_a_coarse_smoke_test_and_few_plies_keeps_the_calibrated_cloth():
    """--quick (issue 22): two plies and a cloth 6.25x coarser in mesh and 5x in step (6.25^2 x 5 = 195x
    fewer vertex-steps per process second), 1 s settling, 160x90 at 6 fps, 40x, no render processes; it
    says its cloth is not calibrated. --few-plies is what --quick was: two plies, 320x180, the cloth
    as calibrated (20 mm, 20 ms)."""
    q = SimOptions(quick=True).effective()
    assert (q.max_plies, q.resolution, q.fps, q.time_scale) == (2, (160, 90), 6, 40.0)
    assert (q.ply_resolution_mm, q.step_s, q.settle_s, q.workers) == (125.0, 0.1, 1.0, 1)
    assert not SimOptions(quick=True).cloth_calibrated and not q.cloth_calibrated
    assert q.effective() == q  # applied twice, the same (the pipeline and the job graph both apply it)
    f = SimOptions(few_plies=True).effective()
    assert (f.max_plies, f.resolution, f.fps, f.time_scale) == (2, (320, 180), 24, 20.0)
    assert (f.ply_resolution_mm, f.step_s, f.settle_s, f.workers) == (20.0, 0.02, 4.0, None)
    assert f.cloth_calibrated and SimOptions().cloth_calibrated
    assert not SimOptions(ply_resolution_mm=40.0).cloth_calibrated
    assert not SimOptions(step_s=0.04).cloth_calibrated and SimOptions(step_s=0.005).cloth_calibrated
    # a smaller request stays: one ply, 4 fps
    small = SimOptions(quick=True, max_plies=1, fps=4).effective()
    assert (small.max_plies, small.fps) == (1, 4)
    args = _cli().parse_args(["p.json", "--few-plies"])
    assert sim_options.from_args(args) == SimOptions(few_plies=True)
    assert "--few-plies" in sim_options.child_argv(args)
