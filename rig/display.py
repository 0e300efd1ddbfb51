"""The observer's screen: the game drawn full screen with pygame (SDL), one frame per action.

Why pygame and not a browser page: the marker of each action must be stamped the moment its
frame reaches the screen. With pygame the rig's own thread calls ``display.flip()`` and
stamps the marker when it returns (a few microseconds later, measured by
``benchmarks/bench_rig_display.py``); a browser page would add a WebSocket round trip and
the browser's compositor between the frame and the stamp, neither under the rig's control.
With ``vsync`` on (the default on a real screen), ``flip`` returns at the buffer swap, so
the stamp follows the vertical blank that starts scanning the frame out; what remains is the
monitor's own input lag, which only a photodiode on the screen can measure (see the rig's
README).

The look is the study pages': the games' own frames (:mod:`games.rendering`, the palette the
browser study takes from :func:`games.specs.game_spec`), scaled by a whole factor so cells
stay crisp, centred on the study pages' background colour; a fixation cross with one line
of instructions during the initial pause; a bump (a move into a wall or an edge) drawn in
the blink colour for the transition time (0.1 s), as in the study.

Tests and headless machines use SDL's ``dummy`` video driver (``SDL_VIDEODRIVER=dummy``,
``driver="dummy"``); :class:`NullDisplay` draws nothing at all.
"""

from __future__ import annotations

import logging
import os
import time
from typing import Protocol

import numpy as np

from games.observed_agent import TRANSITION_S
from games.sap import SAP
from rig.errors import RigError

__all__ = ["BACKGROUND", "Display", "FrameRenderer", "NullDisplay", "PygameDisplay", "make_display"]

logger = logging.getLogger(__name__)

BACKGROUND = (246, 247, 251)
"""The study pages' background (``--bg: #f6f7fb`` in ``frontend/static/studies/study.css``)."""
INK = (29, 35, 48)
"""The study pages' text colour (``--ink: #1d2330``)."""
MUTED = (91, 100, 117)
"""The study pages' secondary text colour (``--muted: #5b6475``)."""


class FrameRenderer:
    """The game frame a SAP leaves on screen (the state after the action), as RGB pixels.

    Uses the game's own ``rgb_array`` rendering on a private env put into the SAP's state, so
    the rig shows exactly what the env (and the browser study) draws.

    Parameters
    ----------
    game : str
        ``"wobble"``, ``"catch"`` or ``"maze"``.
    cell_px : int
        Pixels per cell of the rendered frame before scaling.
    """

    def __init__(self, game: str, *, cell_px: int = 16) -> None:
        from games.registration import make

        self.game = game
        self.env = make(game, render_mode="rgb_array", cell_px=cell_px)
        self.env.reset(seed=0)
        self.game_env = self.env.unwrapped
        n_counters = len(self.game_env.state_names) - len(self.game_env.observation_names)
        self._zeros = (0,) * n_counters

    def frame(self, sap: SAP, *, blink: bool | None = None) -> np.ndarray:
        """RGB frame, shape (height, width, 3) uint8, of the state after ``sap``.

        ``blink=None`` draws the agent in the blink colour when the action bumped (tried to
        move and stayed), found by replaying the action from ``sap.state``.
        """
        if sap.game != self.game:
            raise RigError(f"a {sap.game} SAP shown on a {self.game} display")
        g = self.game_env
        if blink is None:
            g.set_state(tuple(sap.state) + self._zeros)
            g.step(int(sap.action))
            blink = bool(g.bumped)
        g.set_state(tuple(sap.next_state) + self._zeros)
        g._bumped = blink  # the games draw the blink colour from this flag
        return np.asarray(self.env.render())

    def frames(self, sap: SAP) -> tuple[np.ndarray, np.ndarray | None]:
        """``(frame, normal)``: the frame to show at the onset and, after a bump, the frame
        without the blink to show ``transition`` s later (else None)."""
        first = self.frame(sap)
        if not self.game_env.bumped:
            return first, None
        return first, self.frame(sap, blink=False)

    def first_frame(self, state: tuple[int, ...]) -> np.ndarray:
        """The frame of a state before any action (e.g. the start of an episode)."""
        self.game_env.set_state(tuple(state) + self._zeros)
        self.game_env._bumped = False
        return np.asarray(self.env.render())

    def close(self) -> None:
        self.env.close()


class Display(Protocol):
    """What a session shows the observer on."""

    def fixation(self, text: str = "") -> float:
        """Show the fixation cross (and one line of text); returns the flip time."""

    def present(self, frame: np.ndarray) -> float:
        """Show an RGB frame; returns :func:`rig.lsl.local_clock` right after the flip."""

    def pump(self) -> bool:
        """Handle window events and timed redraws; False once the observer asked to stop."""

    def close(self) -> None: ...


class NullDisplay:
    """No screen: :meth:`present` only returns the time (headless rigs, some tests)."""

    name = "none"

    def __init__(self) -> None:
        self.frames = 0

    def fixation(self, text: str = "") -> float:
        from rig.lsl import local_clock

        return local_clock()

    def present(self, frame: np.ndarray) -> float:
        from rig.lsl import local_clock

        self.frames += 1
        return local_clock()

    def pump(self) -> bool:
        return True

    def close(self) -> None:
        pass


class PygameDisplay:
    """A pygame window (full screen by default) showing game frames.

    Parameters
    ----------
    fullscreen : bool
        Full screen on the primary display (``size`` is then the screen's).
    size : (int, int) or None
        Window size in pixels when not full screen (default 1024x768).
    driver : str or None
        SDL video driver (``"dummy"`` for tests; default: SDL's choice or ``SDL_VIDEODRIVER``).
    vsync : bool
        Ask SDL to wait for the vertical blank in ``flip`` (ignored by drivers without one).
    transition : float
        Seconds a bump's blink frame stays before the normal frame is drawn.
    title : str
        Window title.

    Raises
    ------
    RigError
        The display cannot be opened (no screen, no X server: use ``--display none`` or set
        ``SDL_VIDEODRIVER=dummy``).
    """

    name = "pygame"

    def __init__(
        self,
        *,
        fullscreen: bool = True,
        size: tuple[int, int] | None = None,
        driver: str | None = None,
        vsync: bool = True,
        transition: float = TRANSITION_S,
        title: str = "ErrP Lab",
    ) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        if driver:
            os.environ["SDL_VIDEODRIVER"] = driver
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pygame's pkg_resources deprecation
            import pygame
        self.pg = pygame
        try:
            pygame.display.init()
            pygame.font.init()
            flags = pygame.FULLSCREEN if fullscreen else 0
            if fullscreen:
                size = (0, 0)
            size = size or (1024, 768)
            try:
                self.screen = pygame.display.set_mode(size, flags, vsync=int(vsync))
                self.vsync = bool(vsync)
            except pygame.error:
                self.screen = pygame.display.set_mode(size, flags)
                self.vsync = False
        except pygame.error as error:
            raise RigError(
                f"cannot open the display ({error}): run on the rig's screen, or pass "
                "--display none / set SDL_VIDEODRIVER=dummy on a machine without one"
            ) from None
        self.driver = pygame.display.get_driver()
        if not driver and self.driver in ("offscreen", "dummy"):
            pygame.display.quit()
            raise RigError(
                f"no screen to show the game on (SDL fell back to its {self.driver!r} driver: "
                "no X11/Wayland display here); run on the rig's screen, or pass --display "
                "dummy / none deliberately"
            )
        pygame.display.set_caption(title)
        pygame.event.clear()  # no stale key press or quit from an earlier window stops this one
        pygame.mouse.set_visible(False)
        self.size = self.screen.get_size()
        self.transition = float(transition)
        self._font = pygame.font.Font(None, max(24, self.size[1] // 28))
        self._redraw_at: float | None = None
        self._redraw_frame: np.ndarray | None = None
        self._quit = False
        logger.info("display: %s %dx%d vsync=%s", self.driver, *self.size, self.vsync)

    # ---------------------------------------------------------------- drawing
    def _blit(self, frame: np.ndarray) -> None:
        pg = self.pg
        h, w = frame.shape[:2]
        width, height = self.size
        scale = max(1, int(min(0.92 * width / w, 0.8 * height / h)))
        surface = pg.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        if scale > 1:
            surface = pg.transform.scale(surface, (w * scale, h * scale))
        self.screen.fill(BACKGROUND)
        self.screen.blit(surface, ((width - w * scale) // 2, (height - h * scale) // 2))

    def _flip(self) -> float:
        from rig.lsl import local_clock

        self.pg.display.flip()
        return local_clock()

    def fixation(self, text: str = "") -> float:
        pg = self.pg
        self.screen.fill(BACKGROUND)
        cx, cy = self.size[0] // 2, self.size[1] // 2
        arm, thick = max(12, self.size[1] // 40), max(3, self.size[1] // 250)
        pg.draw.rect(self.screen, INK, (cx - arm, cy - thick // 2, 2 * arm, thick))
        pg.draw.rect(self.screen, INK, (cx - thick // 2, cy - arm, thick, 2 * arm))
        if text:
            label = self._font.render(text, True, MUTED)
            self.screen.blit(label, label.get_rect(center=(cx, cy + 4 * arm)))
        self._redraw_at = None
        return self._flip()

    def present(self, frame: np.ndarray, *, normal: np.ndarray | None = None) -> float:
        """Show ``frame``; with ``normal``, draw that one ``transition`` s later (the blink)."""
        self._blit(frame)
        t = self._flip()
        if normal is not None:
            self._redraw_at, self._redraw_frame = t + self.transition, normal
        else:
            self._redraw_at = None
        return t

    def pump(self) -> bool:
        pg = self.pg
        for event in pg.event.get():
            if event.type == pg.QUIT or (
                event.type == pg.KEYDOWN and event.key in (pg.K_ESCAPE, pg.K_q)
            ):
                self._quit = True
        if self._redraw_at is not None:
            from rig.lsl import local_clock

            if local_clock() >= self._redraw_at:
                self._blit(self._redraw_frame)
                self._flip()
                self._redraw_at = None
        return not self._quit

    def close(self) -> None:
        self.pg.display.quit()


def make_display(kind: str, *, fullscreen: bool = True, size=None) -> Display:
    """``"pygame"`` (the screen), ``"dummy"`` (pygame on SDL's dummy driver: everything but
    the pixels reaching a screen) or ``"none"``."""
    if kind == "none":
        return NullDisplay()
    if kind == "dummy":
        return PygameDisplay(fullscreen=False, size=size or (1024, 768), driver="dummy")
    if kind == "pygame":
        return PygameDisplay(fullscreen=fullscreen, size=size)
    raise RigError(f"unknown display {kind!r} (choose pygame, dummy or none)")


def sleep_until(t: float, pump=None) -> bool:
    """Sleep until ``local_clock() >= t``, calling ``pump()`` every 10 ms; False if it says stop."""
    from rig.lsl import local_clock

    while True:
        now = local_clock()
        if pump is not None and not pump():
            return False
        left = t - now
        if left <= 0:
            return True
        time.sleep(min(0.01, left) if left > 0.002 else 0)
