"""Parallel rendering (``plyteam_addon.render.farm``): frame ranges of one saved scene rendered by worker
processes and joined by remuxing, every frame once and in order."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
av = pytest.importorskip("av")

from plyteam.core.base.errors import PlyteamError  # noqa: E402
from plyteam.plyteam_addon.render import farm  # noqa: E402
from plyteam.plyteam_addon.render.video import configure  # noqa: E402

pytestmark = pytest.mark.bpy
FRAMES = 30


def test_frame_ranges_cover_the_range_once_in_order():
    for first, last, n in ((1, 619, 2), (5, 9, 8), (1, 1, 3), (10, 100, 7)):
        r = farm.frame_ranges(first, last, n)
        assert r[0][0] == first and r[-1][1] == last and len(r) == min(n, last - first + 1)
        assert all(a <= b for a, b in r) and all(r[k][1] + 1 == r[k + 1][0] for k in range(len(r) - 1))
        sizes = [b - a + 1 for a, b in r]
        assert max(sizes) - min(sizes) <= 1
    with pytest.raises(PlyteamError):
        farm.frame_ranges(5, 4, 2)


def _moving_box_scene() -> bpy.types.Scene:
    """A white box crossing a black view from left to right, one step per frame: its image column
    tells which frame a picture is."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    s = bpy.context.scene
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 4.0
    cam.location = (0, 0, 10)
    s.collection.objects.link(cam)
    s.camera = cam
    bpy.ops.mesh.primitive_cube_add(size=0.2)
    box = bpy.context.object
    bpy.context.preferences.edit.keyframe_new_interpolation_type = "LINEAR"
    for f, x in ((1, -1.8), (FRAMES, 1.8)):
        box.location.x = x
        box.keyframe_insert("location", index=0, frame=f)
    s.frame_start, s.frame_end = 1, FRAMES
    configure(s, "workbench", (96, 54), 24, 1)
    sh = s.display.shading
    sh.light, sh.color_type, sh.show_shadows = "FLAT", "SINGLE", False
    sh.single_color = (1, 1, 1)
    sh.background_type, sh.background_color = "VIEWPORT", (0, 0, 0)
    return s


def test_parallel_ranges_join_into_one_avi_with_every_frame_in_order(tmp_path):
    s = _moving_box_scene()

    def save(path):
        bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
        return path

    out = farm.render_parallel(
        save, s.frame_start, s.frame_end, tmp_path / "new" / "video.avi", 3
    )  # folder made
    columns, pts, keys = [], [], []
    with av.open(str(out)) as c:
        for pkt in c.demux(video=0):
            if pkt.size:
                keys.append(pkt.is_keyframe)
        c.seek(0)
        for fr in c.decode(video=0):
            img = fr.to_ndarray(format="gray").astype(float)
            cols = np.flatnonzero(img.max(axis=0) > 128)
            columns.append(cols.mean())
            pts.append(fr.pts)
    assert len(pts) == FRAMES and pts == list(range(FRAMES))  # every frame once, consecutive timestamps
    assert all(b > a for a, b in zip(columns, columns[1:], strict=False))  # the box moves right every frame
    assert sum(keys) >= 3  # each range starts on its own key frame: remuxed, not re-encoded into one GOP
    assert sorted(p.name for p in out.parent.iterdir()) == ["video.avi"]  # the ranges' scratch files are gone


def test_a_range_renders_from_the_command_line_as_a_farm_node_would(tmp_path):
    s = _moving_box_scene()
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"), copy=True)
    del s
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.plyteam_addon.render.farm",
            str(tmp_path / "scene.blend"),
            "11",
            "20",
            str(tmp_path / "part.avi"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    with av.open(str(tmp_path / "part.avi")) as c:
        assert sum(1 for _ in c.decode(video=0)) == 10
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "plyteam.plyteam_addon.render.farm",
            str(tmp_path / "none.blend"),
            "1",
            "2",
            str(tmp_path / "x.avi"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "none.blend" in bad.stderr
    assert not (tmp_path / "x.avi").exists()
