"""One gripper's bar turning half a turn in the air, in path space (``timeline.BarTurn``): the share of
the turn at a path position, worked out by hand from the smoothstep 3x² − 2x³, and the same turn seen
from one piece of the route (the analysis times each rest-to-rest piece, the rig keys each piece)."""

from __future__ import annotations

import numpy as np
import pytest
from plyteam.core.motion.timeline import BarTurn


def test_one_ramp_eases_the_share_from_rest_to_rest():
    turn = BarTurn(0.0, ((0.2, 0.6, 1.0),))
    s = np.array([0.0, 0.2, 0.3, 0.4, 0.5, 0.6, 1.0])
    # x = (s - 0.2) / 0.4: 0.25 -> 0.15625, 0.5 -> 0.5, 0.75 -> 0.84375
    assert turn.at(s) == pytest.approx([0.0, 0.0, 0.15625, 0.5, 0.84375, 1.0, 1.0], abs=1e-12)
    # no speed step at either end: the slope in s is 0 at s0 and s1 (6x(1 - x) / 0.4)
    h = 1e-6
    for s0 in (0.2, 0.6):
        assert abs(turn.at(np.array([s0 + h]))[0] - turn.at(np.array([s0 - h]))[0]) < 1e-9


def test_away_and_back_again():
    # turned at the grip, away from it mid-carry (the state stops reaching), back into it by the hover
    turn = BarTurn(1.0, ((0.1, 0.3, 0.0), (0.5, 0.9, 1.0)))
    assert turn.at(np.array([0.0, 0.2, 0.4, 0.7, 1.0])) == pytest.approx([1.0, 0.5, 0.0, 0.5, 1.0], abs=1e-12)


@pytest.mark.parametrize(("i0", "i1"), [(0, 1), (1, 5), (5, 9)])
def test_a_piece_sees_the_routes_turn(i0, i1):
    # the route of 9 segments (held, clear, 8 transport steps), its pieces between rests at 1 and 5;
    # the ramp spans the rest at waypoint 5, so two pieces each hold part of it
    turn = BarTurn(0.0, ((3.5 / 9, 7.0 / 9, 1.0),))
    x = np.linspace(0.0, 1.0, 41)
    on = turn.on(i0, i1, 9)
    assert on.at(x) == pytest.approx(turn.at((i0 + x * (i1 - i0)) / 9), abs=1e-12)
    assert on.start == turn.start


def test_a_turn_with_no_ramp_keeps_its_state():
    assert BarTurn(1.0, ()).at(np.linspace(0, 1, 5)) == pytest.approx([1.0] * 5)
