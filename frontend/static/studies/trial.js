// One timed trial: the agent's moves shown on a fixed schedule, and the participant's keys.
//
// Timing rules (what the analysis relies on):
// - each move is drawn inside a requestAnimationFrame callback, and its onset is that
//   callback's timestamp: the first frame that shows the move;
// - the schedule is absolute (first move at t0 + lead-in, then every interval), so a late
//   frame never shifts the moves after it; a move painted more than one frame after its
//   scheduled time counts as a late onset;
// - a response is the keydown's event.timeStamp (when the key went down, not when the
//   handler ran), assigned to the move on screen at that instant: the latest onset before
//   it. A move's record is closed 100 ms after its window ended, so a key pressed just
//   before the next move but handled just after it still counts for the right move.

const GRACE_MS = 100;

function sameCell(a, b) {
  return a[0] === b[0] && a[1] === b[1];
}

function moveRecord(m, interrupted) {
  return {
    type: "move",
    phase: m.phase,
    instance: m.instance,
    trial: m.trial,
    move: m.move,
    onset: m.onset,
    scheduled: m.scheduled,
    origin: m.origin,
    response: m.response,
    response_ts: m.response_ts,
    extra_presses: m.extra_presses,
    interrupted,
  };
}

export function runTrial(options) {
  const {
    view, moves, startIndex, intervalMs, leadInMs, phase, instance, trial, keys, store,
    outbox, stats, blinkMs = 150, onCountdown = () => {}, onProgress = () => {},
    onPressed = () => {},
  } = options;
  return new Promise((resolve) => {
    let t0 = null;
    let next = startIndex;
    let current = null; // the move on screen
    const closing = []; // moves whose window ended, kept GRACE_MS for late-handled keys
    let finished = false;
    let lastCountdown = null;
    view.place(moves[startIndex].from);
    stats.pause();

    function openMoves() {
      return closing.concat(current ? [current] : []);
    }

    function persistOpen() {
      store.setOpen(openMoves().map((m) => Object.assign(moveRecord(m, false), {
        windowEnd: m.windowEnd === undefined ? null : m.windowEnd,
      })));
    }

    function close(m, interrupted) {
      store.add(moveRecord(m, interrupted));
      outbox.poke();
    }

    function onKey(event) {
      if (event.repeat || event.ctrlKey || event.metaKey || event.altKey) return;
      const key = (event.key || "").toLowerCase();
      const kind = key === keys.correct ? "correct" : key === keys.wrong ? "wrong" : null;
      if (!kind) return;
      event.preventDefault();
      const t = event.timeStamp;
      let target = null;
      for (const m of openMoves()) {
        const end = m.windowEnd === undefined ? Infinity : m.windowEnd;
        if (m.onset <= t && t < end && (!target || m.onset > target.onset)) target = m;
      }
      if (!target) return; // before the first move or after the last window
      if (target.response === null) {
        target.response = kind;
        target.response_ts = t;
      } else {
        target.extra_presses += 1;
      }
      persistOpen();
      store.persistNow(); // a response is written at once (outside any frame's drawing)
      onPressed(kind);
    }

    function finish(reason) {
      finished = true;
      window.removeEventListener("keydown", onKey, true);
      document.removeEventListener("visibilitychange", onVisibility);
      store.setOpen(null);
      store.persistNow();
      resolve({ completed: reason === "done", reason, next });
    }

    function onVisibility() {
      if (document.visibilityState !== "hidden" || finished) return;
      // The tab was hidden: frames stop, so the trial pauses. What was shown is kept; the
      // move on screen is marked interrupted; the rest is shown after the pause.
      stats.hidden += 1;
      for (const m of closing.splice(0)) close(m, false);
      if (current) close(current, current.windowEnd === undefined);
      current = null;
      finish("hidden");
    }

    function tick(ts) {
      if (finished) return;
      stats.frame(ts);
      if (t0 === null) t0 = ts;
      const frame = stats.median();
      const firstAt = t0 + leadInMs;
      if (ts < firstAt - frame / 2) {
        const seconds = Math.ceil((firstAt - ts) / 1000);
        if (seconds !== lastCountdown) onCountdown(seconds);
        lastCountdown = seconds;
      } else if (lastCountdown !== 0) {
        onCountdown(0);
        lastCountdown = 0;
      }
      if (current && current.bump && view.blinking && ts >= current.onset + blinkMs - frame / 2) {
        view.place(current.to);
      }
      if (next < moves.length) {
        const scheduled = firstAt + (next - startIndex) * intervalMs;
        if (ts >= scheduled - frame / 2) {
          const move = moves[next];
          const bump = sameCell(move.from, move.to);
          view.place(move.to, { blink: bump });
          if (ts - scheduled > frame) stats.lateOnsets += 1;
          if (current) {
            current.windowEnd = ts;
            closing.push(current);
          }
          current = {
            phase, instance, trial, move: next, onset: ts, scheduled,
            origin: performance.timeOrigin, response: null, response_ts: null,
            extra_presses: 0, bump, to: move.to,
          };
          document.dispatchEvent(new CustomEvent("study:move-shown", {
            detail: {
              phase, instance, trial, move: next, onset: ts, scheduled, interval: intervalMs,
              to: move.to, bump,
            },
          }));
          next += 1;
          onProgress(next, moves.length);
          persistOpen();
        }
      } else if (current && current.windowEnd === undefined) {
        current.windowEnd = current.onset + intervalMs;
        closing.push(current);
        current = null;
      }
      while (closing.length && ts >= closing[0].windowEnd + GRACE_MS) {
        close(closing.shift(), false);
        persistOpen();
      }
      if (next >= moves.length && !current && !closing.length) {
        finish("done");
        return;
      }
      requestAnimationFrame(tick);
    }

    window.addEventListener("keydown", onKey, true);
    document.addEventListener("visibilitychange", onVisibility);
    requestAnimationFrame(tick);
  });
}

// After a reload: moves that were on screen when the page went away become records.
export function recoverOpenMoves(store) {
  const open = store.state.open || [];
  for (const m of open) {
    const record = Object.assign({}, m);
    delete record.windowEnd;
    record.interrupted = m.windowEnd === null;
    if (!store.isMoveDone(m.phase, m.instance, m.trial, m.move)) store.add(record);
  }
  store.setOpen(null);
  store.persistNow();
  return open.length;
}
