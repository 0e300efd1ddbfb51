"""Drive the study page in a real browser (Playwright, sync API), for the browser tests.

:data:`OBSERVER_JS` is an init script that follows the study from outside, as a tool would:
it logs every ``study:move-shown`` event and every keydown, and - independently of the
study's own onset - finds the first frame whose rendered canvas shows each move, by sampling
the canvas after every frame (a ``MessageChannel`` task posted from a ``requestAnimationFrame``
callback runs after that frame's rendering).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

OBSERVER_JS = r"""
(() => {
  const log = { shown: [], observed: [], keys: [], frames: 0, colours: null };
  window.__studyTest = log;
  const pending = [];
  document.addEventListener("study:move-shown", (event) => {
    log.shown.push(Object.assign({ handledAt: performance.now() }, event.detail));
    pending.push(event.detail);
  });
  window.addEventListener("keydown", (event) => {
    log.keys.push({ key: event.key, ts: event.timeStamp, handled: performance.now() });
  }, true);
  function hex(value) {
    const n = parseInt(value.slice(1), 16);
    return [(n >> 16) & 255, (n >> 8) & 255, n & 255];
  }
  const channel = new MessageChannel();
  channel.port1.onmessage = (message) => {
    const frameTs = message.data;
    if (!pending.length || !log.colours) return;
    const canvas = document.getElementById("maze");
    if (!canvas) return;
    const context = canvas.getContext("2d");
    const cols = Number(canvas.dataset.cols);
    const cell = canvas.width / cols;
    for (let i = 0; i < pending.length; ) {
      const move = pending[i];
      const x = Math.floor((move.to[1] + 0.5) * cell);
      const y = Math.floor((move.to[0] + 0.5) * cell);
      const pixel = context.getImageData(x, y, 1, 1).data;
      const want = hex(move.bump ? log.colours.blink : log.colours.agent);
      const match = want.every((v, k) => Math.abs(v - pixel[k]) <= 2);
      if (match) {
        log.observed.push({
          phase: move.phase, instance: move.instance, trial: move.trial, move: move.move,
          observed: frameTs, reported: move.onset,
        });
        pending.splice(i, 1);
      } else {
        i += 1;
      }
    }
  };
  function tick(timestamp) {
    log.frames += 1;
    channel.port2.postMessage(timestamp);
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
})();
"""


VIEW_JS = "(document.getElementById('study') || {dataset: {}}).dataset.view"


def press_at(cdp, *, key: str, epoch_ms: float) -> None:
    """Press and release ``key`` (a lower-case letter) with the keydown stamped ``epoch_ms``.

    Chromium gives the keydown event this time as its ``timeStamp`` (CDP's ``timestamp`` is the
    time the event occurred), so a test knows to the microsecond when "the key went down"
    whatever the delivery delay.
    """
    code = ord(key.upper())
    base = {"key": key, "code": f"Key{key.upper()}", "windowsVirtualKeyCode": code}
    cdp.send(
        "Input.dispatchKeyEvent",
        {"type": "keyDown", "text": key, "timestamp": epoch_ms / 1000.0, **base},
    )
    cdp.send(
        "Input.dispatchKeyEvent", {"type": "keyUp", "timestamp": epoch_ms / 1000.0 + 0.05, **base}
    )


class StudyDriver:
    """Plays a study in a Playwright page: consent, screens, trials, surveys.

    Parameters
    ----------
    page : playwright.sync_api.Page
    base_url : str
        ``http://127.0.0.1:PORT``.
    slug : str
    frame : playwright.sync_api.Frame or None
        The iframe the study runs in (MTurk's ExternalQuestion), if not the page itself.
    """

    def __init__(self, page, base_url: str, slug: str, *, frame=None) -> None:
        self.page = page
        self.frame = frame  # a study embedded in an iframe (MTurk); else the page itself
        self.base_url = base_url.rstrip("/")
        self.slug = slug
        self.answered: set[tuple] = set()
        # Moves that were already off the screen when the driver first saw them (a loaded
        # machine can keep the driver from polling within one move interval): no key is
        # pressed for them, since a press would land on the move shown now.
        self.missed: set[tuple] = set()
        # Presses that reached the page after the move they were meant for had gone (the
        # harness was slower than one move interval between polling and pressing): the
        # intended move -> the move whose window the key went down in (None: no move).
        # Checked from the keydown's own timeStamp, so a test can tell harness delay from a
        # study that lost or misassigned a key.
        self.misdirected: dict[tuple, tuple | None] = {}
        page.add_init_script(OBSERVER_JS)

    @property
    def target(self):
        """Where the study runs: the iframe, or the page."""
        return self.frame if self.frame is not None else self.page

    def url(self, path: str = "") -> str:
        return f"{self.base_url}/study/{self.slug}/{path}"

    def view(self) -> str | None:
        return self.target.evaluate(VIEW_JS)

    def consent(self, query: str = "") -> None:
        """Open the study link (unless it runs in an iframe already there) and agree."""
        if self.frame is None:
            self.page.goto(self.url() + (f"?{query}" if query else ""))
        self.target.get_by_role("button", name="I agree to take part").click()
        self.wait_for("location.pathname.endsWith('/run/')")
        self.wait_view_not("loading")

    def wait_for(self, expression: str, timeout: float = 30.0, poll: float = 0.02):
        """Poll a JS expression until it is truthy (``page.wait_for_function`` compiles its
        predicate with ``eval``, which the study page's CSP forbids)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                value = self.target.evaluate(expression)
            except Exception as error:  # noqa: BLE001 - a navigation destroyed the context
                if "context was destroyed" not in str(error) and "navigat" not in str(error):
                    raise
                value = None
            if value:
                return value
            if time.monotonic() > deadline:
                raise TimeoutError(f"{expression!r} still false after {timeout} s")
            self.page.wait_for_timeout(poll * 1000)

    def wait_view(self, name: str, timeout: float = 30.0) -> None:
        self.wait_for(f"{VIEW_JS} === {json.dumps(name)}", timeout)

    def wait_view_not(self, name: str, timeout: float = 30.0) -> None:
        self.wait_for(f"({VIEW_JS} || null) !== null && {VIEW_JS} !== {json.dumps(name)}", timeout)

    def unreliable(self) -> set[tuple]:
        """Moves whose stored response says nothing about the study: missed, or pressed late."""
        landed = {m for m in self.misdirected.values() if m is not None}
        return self.missed | set(self.misdirected) | landed

    def _check_landing(self, ident: tuple) -> None:
        """Find the move on screen when the last key went down (its ``event.timeStamp``); if it
        is not ``ident``, record the press in :attr:`misdirected`."""
        ts, shown = self.target.evaluate(
            "[(window.__studyTest.keys.at(-1) || {}).ts, window.__studyTest.shown]"
        )
        landed = None
        for detail in shown:
            if ts is not None and detail["onset"] <= ts < detail["onset"] + detail["interval"]:
                landed = (detail["phase"], detail["instance"], detail["trial"], detail["move"])
        if landed != ident:
            self.misdirected[ident] = landed

    def shown(self) -> list[dict]:
        return self.target.evaluate("window.__studyTest.shown")

    def set_colours(self, colours: dict) -> None:
        self.target.evaluate(f"window.__studyTest.colours = {json.dumps(colours)}")

    def fill_survey(self, answers: dict | None = None) -> None:
        """Answer every item: the middle of each Likert scale, "yes", the first option."""
        target = self.target
        for fieldset in target.locator("form.survey fieldset").all():
            key = fieldset.get_attribute("data-key")
            radios = fieldset.locator("input[type=radio]")
            count = radios.count()
            if answers and key in answers:
                fieldset.locator(f"input[value='{answers[key]}']").check()
            elif count:
                radios.nth(count // 2 if count > 2 else 0).check()
        target.get_by_role("button", name="Continue").click()

    def drive(
        self,
        *,
        until: str = "done",
        respond: Callable[[dict], str | None] | None = None,
        on_tick: Callable[[], None] | None = None,
        timeout: float = 120.0,
        survey_answers: dict | None = None,
    ) -> None:
        """Play the study until the page shows view ``until``.

        ``respond(detail)`` is called once for the move on screen (``detail`` is the
        ``study:move-shown`` event's) and returns the key to press now, or None. A move that
        was replaced before the driver polled goes to :attr:`missed` instead.
        """
        deadline = time.monotonic() + timeout
        page = self.page
        while True:
            view = self.view()
            if view == until:
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"study still on view {view!r} after {timeout} s")
            if view == "error":
                raise AssertionError(
                    "study error: " + self.target.locator("#view-error").inner_text()
                )
            if view in ("instructions", "welcome-back", "ready", "paused"):
                page.keyboard.press("Space")
                self.wait_view_not(view, timeout=10)
                continue
            if view == "survey":
                self.fill_survey(survey_answers)
                self.wait_for(
                    f"{VIEW_JS} !== 'survey' || document.querySelector('form.survey button')"
                    ".disabled",
                    timeout=10,
                )
                continue
            if view == "trial" and respond is not None:
                shown = self.shown()
                for i, detail in enumerate(shown):
                    ident = (detail["phase"], detail["instance"], detail["trial"], detail["move"])
                    if ident in self.answered or ident in self.missed:
                        continue
                    if i < len(shown) - 1:
                        self.missed.add(ident)
                        continue
                    self.answered.add(ident)
                    key = respond(detail)
                    if key:
                        page.keyboard.press(key)
                        self._check_landing(ident)
            if on_tick is not None:
                on_tick()
            page.wait_for_timeout(15)
