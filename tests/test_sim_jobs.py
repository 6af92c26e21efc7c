"""The job-split simulation against the monolithic bake, and its jobs on Dask (issue 22).

Three plies of the sample that lie on each other (P02, then P08 and P15 over it; P15 also over P08):
baked monolithically, and as one job per ply with the plies under it replayed from their caches. The
monolithic bake is one-way already (a ply collides with the plies released before its contact, never
the other way round), so the split can only differ by what the replayed colliders carry: the same
verdicts and each ply's settled shape within 1 mm RMS of the monolithic one (issue 22).

The comparison needs the same cloth on both sides, not the calibrated one: the plies are remeshed at
40 mm (4x fewer vertices than 20 mm, the solver's cost per step falls with them) and settle 1 s, so
each bake is a quarter of the calibrated one's; it still takes minutes and is marked ``minutes``
(the LTS lane leaves it out). The retried bake uses ``--quick``'s coarse cloth: it needs a
deterministic bake, not a calibrated one. (The smallest other triple of the sample that stacks three
deep, P10/P12/P17, is 1.01 m² against P02/P08/P15's 1.33 m²: not worth the change of plies.)
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

pytest.importorskip("bpy")

from plyteam.core.model import sim_jobs  # noqa: E402
from plyteam.core.model.sim_options import SimOptions  # noqa: E402
from sim_plans import make_plan  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.slow]

PLIES = ["P02", "P08", "P15"]
#: the same cloth on both sides, coarser than the calibrated 20 mm, and 1 s of settling (default 4 s)
OPTS = SimOptions(settle_s=1.0, ply_resolution_mm=40.0)


def _rms_mm(a: np.ndarray, b: np.ndarray) -> float:
    return 1000.0 * float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


@pytest.mark.minutes
def test_job_split_bake_matches_the_monolithic_bake(tmp_path):
    from plyteam.core.cli.commands.simulate_jobs import plan_graph
    from plyteam.plyteam_addon.sim import pipeline

    plan = tmp_path / "plan.json"
    make_plan(plan, PLIES, ["R1", "R2"])
    graph, _, _ = plan_graph(str(plan), OPTS, 0)
    # worked out from the sample's meshes: P08 and P15 lie on P02, P15 on P08 too
    assert {p: set(graph.bake_deps(p)) for p in PLIES} == {
        "P02": set(),
        "P08": {"P02"},
        "P15": {"P02", "P08"},
    }

    info = pipeline.build_scene(plan, OPTS)
    pipeline.bake(info)
    mono_doc = pipeline.run_checks(info)
    mono = {p: s.final.copy() for p, s in info.sampler.plies.items()}

    caches = tmp_path / "caches"
    caches.mkdir()
    for job in graph.of_kind(sim_jobs.JobKind.BAKE):
        pipeline.bake_ply(plan, job.ply, caches, graph.bake_deps(job.ply), OPTS)
    split = pipeline.build_scene(plan, OPTS)
    pipeline.replay_all(split, caches)
    pipeline.bake(split)
    split_doc = pipeline.run_checks(split)

    rms = {p: _rms_mm(mono[p], split.sampler.plies[p].final) for p in PLIES}
    print("job-split vs monolithic, settled shape RMS mm:", {p: round(v, 4) for p, v in rms.items()})
    assert all(v <= 1.0 for v in rms.values()), rms
    for p in PLIES:
        a, b = mono_doc.ply(p), split_doc.ply(p)
        assert a.verdict == b.verdict, (p, a, b)
        assert a.deviation_rms_mm is not None and b.deviation_rms_mm is not None
        assert abs(a.deviation_rms_mm - b.deviation_rms_mm) <= 1.0
    assert mono_doc.flagged == split_doc.flagged


def _cache(result: dict) -> np.ndarray:
    import io

    with np.load(io.BytesIO(result["npz"])) as z:
        return z["co"].copy()


def test_a_killed_workers_bake_is_retried_with_the_same_result(tmp_path):
    """A LocalCluster worker killed (SIGKILL, by its pid) while its Blender child runs the job: Dask
    re-runs the job on the restarted worker, the cache is the same, and the killed worker's Blender is
    gone (a coarse cloth, --quick: the re-run must be the same bake, not a calibrated one)."""
    import psutil
    from distributed import Client, LocalCluster
    from plyteam.core.cli.commands.simulate_jobs import bake_task

    plan = tmp_path / "plan.json"
    make_plan(plan, ["P22"], ["R2"], pair=False)  # 521 vertices: the cheapest ply of the sample
    argv = ["--quick"]
    reference = _cache(bake_task(str(plan), "P22", argv, None))

    with (
        LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        fut = client.submit(bake_task, str(plan), "P22", argv, None, pure=False)
        deadline = time.monotonic() + 300
        blender: list[psutil.Process] = []
        while not blender and time.monotonic() < deadline:
            time.sleep(0.5)
            for pid in client.run(os.getpid).values():
                kids = psutil.Process(pid).children(recursive=True)
                blender = [k for k in kids if "plyteam_addon.sim.batch" in " ".join(k.cmdline())]
                victim = pid
        assert blender, "the bake's Blender child never started"
        time.sleep(1.0)  # into the job
        os.kill(victim, signal.SIGKILL)
        result = fut.result(timeout=600)
        assert result["pid"] != victim  # re-run on the restarted worker
        gone = psutil.wait_procs(blender, timeout=10)[1]
        assert not gone, f"Blender children outlived their killed worker: {gone}"
    again = _cache(result)
    assert again.shape == reference.shape
    diff_mm = 1000 * float(np.max(np.abs(again - reference)))
    print(f"retried bake vs reference: max difference {diff_mm:.6f} mm")
    assert diff_mm <= 0.01
