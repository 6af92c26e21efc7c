"""The replayed programs as the Blender rigs and plies take them (``plyteam simulate PLAN --program DIR``).

The contract between the programs read back and the scene (docs/execution.md, *Replay in Blender*):
the simulation child calls :func:`load` with the program folder and the overrides, and builds its scene
from what it returns instead of from the plan's motion:

- :meth:`ReplayMotion.rig_keys`: every frame's rig key (``core.motion.rig.RigKey``, what
  ``plyteam_addon.sim.rigs.write_keys`` writes), sampled from the replay's trajectory
  (``replayed.replayed_trajectory``): the arm (A1..A6, E1) is the program's as the controller model
  moves it; the channels no output drives (each gripper on the flange, the bar's spread, the snakes'
  bend) the plan's at the *plan time* the robot's program has reached.
- :meth:`ReplayMotion.ply_events`: each ply's events in replay time. Grip and release are the
  program's gripper outputs (``$OUT[n] = TRUE`` / ``FALSE``) as the replay fires them (a gripper's k-th
  grip of the plan is its program's k-th switching on); the others (pick
  start, lift, over the drop, contact) the plan's, moved to when the replay's robot reaches that plan
  time; each ply frozen as ``timeline.ply_events`` freezes it, on these times.

Nothing of the plan's own timing reaches the robots: a slowed robot grips, lifts and releases its ply
when its program gets there.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..base.errors import InputError
from ..model.report import HandshakeWaits, Replay
from ..motion.layout import RobotLayout
from ..motion.rig import RigKey
from ..motion.timeline import PlyEvents, freeze_before_later
from . import program, replayed

#: how far (s of plan time) a gripper output of the program may be from the plan's grip or release it
#: is matched to (in order, :meth:`ReplayMotion.ply_events`): the program keys the plan every KEY_S (a
#: waypoint moves to the nearest key, half a key), and a real arm's leg that the plan's phase split
#: gives less than its PTP needs ends that many keys later (``timeline.on_frames``: 0.17 s on the
#: sample's KR 210 cell); a gripper's outputs of one kind are a whole pick-and-place apart, so this
#: only tells a program of another plan
OUTPUT_TOL_S = 10 * program.KEY_S


@dataclass(frozen=True)
class Clock:
    """A robot's replay against its plan: at replay time ``t[i]`` its program has run ``plan_t[i]`` s of
    the plan (non-decreasing: a handshake wait holds the plan time while the clock runs)."""

    t: np.ndarray
    plan_t: np.ndarray

    def replay_time(self, plan_t: float) -> float:
        """When the replay first reaches ``plan_t``; past the program's end, the wall clock runs on."""
        s, t = self.plan_t, self.t
        if plan_t >= s[-1]:
            return float(t[-1] + (plan_t - s[-1]))
        i = int(np.searchsorted(s, plan_t, side="left"))
        if i == 0:
            return float(t[0])
        return float(t[i - 1] + (plan_t - s[i - 1]) / (s[i] - s[i - 1]) * (t[i] - t[i - 1]))


@dataclass(frozen=True)
class Switch:
    """A gripper output of the program: at replay time ``t`` (plan time ``plan_t``) ``gripper`` on/off."""

    t: float
    plan_t: float
    gripper: str
    on: bool


def switches(prog: program.Program, run) -> list[Switch]:
    """The program's gripper outputs with the replay's time (``run.outputs``, in order) and the plan time
    the program had run when it fired them (its moves' and dwells' seconds before them)."""
    plan_t, at = 0.0, []
    for s in prog.steps:
        if isinstance(s, program.Move | program.Dwell):
            plan_t += s.seconds
        elif isinstance(s, program.Output):
            at.append(plan_t)
    if len(at) != len(run.outputs):
        raise AssertionError("the replay fires every output of the program once")
    return [Switch(t, p, g, on) for (t, g, on), p in zip(run.outputs, at, strict=True)]


@dataclass(frozen=True)
class ReplayMotion:
    """What the Blender scene takes from a replay: per robot its motion, clock and gripper outputs."""

    replay: replayed.Replayed
    clocks: dict[str, Clock]
    switches: dict[str, list[Switch]]

    @property
    def makespan_s(self) -> float:
        return self.replay.makespan_s

    def rig_keys(self, robot: RobotLayout, frame_s: float, last_frame: int) -> list[RigKey]:
        """The rig's key at every frame 1..``last_frame`` (frame f at (f - 1) · ``frame_s`` s): the
        replay's trajectory there, every channel; LINEAR between them as the rig writes them."""
        traj = self.replay.trajectories[robot.id]
        ids = traj.gripper_ids
        times = (np.arange(1, last_frame + 1) - 1) * frame_s
        states = [traj.state(float(t)) for t in times]
        bases = robot.base_matrices(np.array([s.carriage_m for s in states]))
        return [
            RigKey(
                f,
                s.carriage_m,
                bases[i],
                s.q,
                {g: (s.loc[j], s.quat[j]) for j, g in enumerate(ids)},
                s.spread_m,
                {g: float(s.bend[j]) for j, g in enumerate(ids)},
                0.0,  # the program's joints: no IK solved here
                traj.labels[traj.segment(float(times[i]))],
            )
            for i, (f, s) in enumerate(zip(range(1, last_frame + 1), states, strict=True))
        ]

    def _output(self, robot: str, gripper: str, on: bool, plan_t: float, ply: str, rank: int) -> float:
        """Replay time of ``gripper``'s ``rank``-th output of that kind (the ``rank``-th of the plan's
        grips, or releases, with that gripper), which must lie within :data:`OUTPUT_TOL_S` of the plan's
        ``plan_t`` (one line if it does not, or if the program has no such output)."""
        cands = [s for s in self.switches[robot] if s.gripper == gripper and s.on == on]
        best = cands[rank] if rank < len(cands) else None
        if best is None or abs(best.plan_t - plan_t) > OUTPUT_TOL_S + 1e-6:
            what = "on" if on else "off"
            raise InputError(
                f"{self.replay.folder}/{replayed.program_file(robot)}: no output switching {gripper} {what} "
                f"near plan time {plan_t:.2f} s (ply {ply}): the programs were not exported from this plan"
            )
        return best.t

    def ply_events(self, plan_events: dict[str, PlyEvents], settle_s: float) -> dict[str, PlyEvents]:
        """``plan_events`` (``timeline.ply_events``) in replay time: grip = the last of the ply's grippers
        switched on, release = the first switched off (the program's outputs); the others where the
        latest of the ply's robots reaches them; then frozen as the plan's are."""
        owner = {g.id: r.id for r in self.replay.layout.robots for g in r.grippers}
        # each gripper's grips and releases in plan order: the k-th is its program's k-th output of the kind
        rank: dict[tuple[str, bool, str], int] = {}
        for on in (True, False):
            for g in {g for ev in plan_events.values() for g in ev.grippers}:
                times = sorted(
                    (ev.grip if on else ev.release, p) for p, ev in plan_events.items() if g in ev.grippers
                )
                rank.update({(g, on, p): k for k, (_t, p) in enumerate(times)})
        out: dict[str, PlyEvents] = {}
        for ply, ev in plan_events.items():

            def when(plan_t: float, ev: PlyEvents = ev) -> float:
                return max(self.clocks[r].replay_time(plan_t) for r in ev.robots)

            grip = max(self._output(owner[g], g, True, ev.grip, ply, rank[g, True, ply]) for g in ev.grippers)
            release = min(
                self._output(owner[g], g, False, ev.release, ply, rank[g, False, ply]) for g in ev.grippers
            )
            out[ply] = replace(
                ev,
                pick_start=when(ev.pick_start),
                grip=grip,
                lift=when(ev.lift),
                place_start=when(ev.place_start),
                over=when(ev.over),
                contact=when(ev.contact),
                release=release,
                settle_until=release + settle_s,
            )
        return freeze_before_later(out, settle_s)

    def summary(self) -> Replay:
        """The report's ``replay`` block: folder, overrides (%), makespans, each robot's waits."""
        rp = self.replay
        return Replay(
            program=str(Path(rp.folder).resolve()),
            override_percent={rid: round(100 * rp.override.get(rid, 1.0), 3) for rid in rp.programs},
            makespan_s=round(rp.makespan_s, 3),
            plan_makespan_s=round(rp.plan_makespan_s, 3),
            waits={
                rid: HandshakeWaits(len(r.waits), round(sum(b - a for a, b, _, _ in r.waits), 3))
                for rid, r in rp.runs.items()
            },
            points_from_plan_deg=round(rp.deviation, 6),
        )


def load(plan_path: Path, folder: Path, override: dict[str, float]) -> ReplayMotion:
    """The programs in ``folder`` read back and replayed (``replayed.load_replay``: one line on bad
    input), with each robot's clock and gripper outputs."""
    rp = replayed.load_replay(Path(plan_path), Path(folder), override)
    clocks, sw = {}, {}
    for rid, prog in rp.programs.items():
        a = replayed.anchors(prog, rp.runs[rid])
        clocks[rid] = Clock(np.array([x.t for x in a]), np.array([x.plan_t for x in a]))
        sw[rid] = switches(prog, rp.runs[rid])
    return ReplayMotion(rp, clocks, sw)
