"""The display draws what the games draw, blinks on a bump, and stamps at the flip."""

import itertools

import numpy as np
import pytest

from games.observed_agent import iter_observation
from games.registration import make
from rig.display import BACKGROUND, INK, FrameRenderer, PygameDisplay, make_display
from rig.errors import RigError


@pytest.mark.parametrize("game", ["maze", "catch", "wobble"])
def test_frames_are_the_games_own_rendering_of_the_state_after_the_action(game):
    env = make(game, render_mode="rgb_array")
    renderer = FrameRenderer(game)
    for sap, played in itertools.islice(iter_observation(game, seed=3, p_err=0.4, env=env), 40):
        assert np.array_equal(renderer.frame(sap), played.render()), sap
    env.close()


def test_a_bump_blinks_then_shows_the_normal_frame():
    renderer = FrameRenderer("maze")
    saps = [s for s, _ in itertools.islice(iter_observation("maze", seed=1, p_err=0.6), 60)]
    bumps = [s for s in saps if s.state == s.next_state]
    moves = [s for s in saps if s.state != s.next_state]
    assert bumps and moves
    first, normal = renderer.frames(bumps[0])
    assert normal is not None and not np.array_equal(first, normal)
    assert renderer.frames(moves[0])[1] is None
    with pytest.raises(RigError, match="a maze SAP shown on a catch display"):
        FrameRenderer("catch").frame(moves[0])


def test_the_pygame_display_shows_the_frame_and_returns_the_flip_time():
    from rig.lsl import local_clock

    display = PygameDisplay(fullscreen=False, size=(400, 300), driver="dummy", transition=0.05)
    try:
        t = display.fixation("watch")
        assert tuple(display.screen.get_at((200, 150)))[:3] == INK  # the cross
        assert tuple(display.screen.get_at((5, 5)))[:3] == BACKGROUND
        frame = np.zeros((10, 10, 3), np.uint8)
        frame[:] = (10, 200, 30)
        normal = frame.copy()
        normal[:] = (200, 10, 30)
        before = local_clock()
        onset = display.present(frame, normal=normal)
        after = local_clock()
        assert t < before <= onset <= after
        assert tuple(display.screen.get_at((200, 150)))[:3] == (10, 200, 30)
        while local_clock() < onset + 0.06:
            assert display.pump(), "the display says the observer asked to stop"
        assert tuple(display.screen.get_at((200, 150)))[:3] == (200, 10, 30)
    finally:
        display.close()


def test_unknown_display_kind_is_refused():
    with pytest.raises(RigError, match="unknown display 'crt'"):
        make_display("crt")


def test_no_screen_is_an_error_unless_a_headless_driver_was_asked_for(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")  # what SDL falls back to without a screen
    with pytest.raises(RigError, match="no screen to show the game on"):
        PygameDisplay(fullscreen=False)
    PygameDisplay(fullscreen=False, driver="offscreen").close()  # asked for: fine
