"""Benchmark of the rig's display and markers: display-to-marker offset, and CPU of a session.

Run ``python benchmarks/bench_rig_display.py`` (about 4 minutes) or ``--quick`` (about 90 s);
writes ``benchmarks/results/rig_display.json`` and prints a summary.

Part 1, the display-to-marker offset, on a real :class:`rig.session.ObservationSession`
(BrainFlow SYNTHETIC board, markers to BrainFlow ``insert_marker``, an LSL outlet and an
OpenViBE TCP tagging server on a loopback port), one SAP every ``--interval`` s, for each
display (pygame on SDL's ``dummy`` driver, pygame on SDL's ``offscreen`` driver where this SDL
has it, and no display). All times are :func:`rig.lsl.local_clock`, in ms:

- ``present``: from the start of drawing the frame (scale + blit) to the return of
  ``display.flip()``; the onset is stamped at that return;
- ``stamp_after_flip``: from the flip's return to the moment every sink had taken the
  marker (``ShownMarker.stamped - onset``): the software display-to-marker offset;
- ``sink_<name>``: the time each sink's ``send`` took; ``sinks_cpu``: the CPU time of all
  sends of one marker on the showing thread (the work itself: on a loaded machine the
  wall-clock tails are time spent waiting for a core);
- ``openvibe_arrival``: the tag's arrival at the TCP tagging server - onset (what OpenViBE
  would stamp with timestamp 0);
- ``lsl_receive``: an LSL inlet's receipt of the marker (a thread blocked in
  ``pull_sample``) - onset; the marker's timestamp *is* the onset (``lsl_timestamp_error``
  is the largest difference, expected 0);
- ``brainflow_row_lag``: where BrainFlow put the code (the next sample the board delivered
  after ``insert_marker``) - the onset's place on the recording's fitted sample clock;
- reference, same run: ``clock_call``, two back-to-back ``local_clock()`` calls.

On a real screen the frame reaches the glass after the flip: with vsync, ``flip`` returns at
the buffer swap, and the monitor's input lag (typically 1-2 refresh periods plus pixel
response) follows; no software can see it, a photodiode on the screen can. The dummy and
offscreen drivers have no vertical blank, so their ``present`` is drawing time only.

Part 1b, the alternative not chosen (:func:`browser_page`): a local browser page asked to
draw each frame, with the delay from the request to the animation frame the page drew in
and to its answer back at the rig.

Part 2, CPU: ``errp rig observe`` (SYNTHETIC board, pygame on the dummy driver, the paper's
1.5 s interval) runs for ``--cpu-seconds`` s in its own process; its CPU time (user + system,
children included) over the wall time is reported as a share of one core, beside the same
with ``--display none`` and, as the reference, a process that only reads the board at the
same poll rate. Also ``errp rig virtual-subject`` + ``errp rig observe --board LSL``: the CPU
of each process.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ERRP = Path(sys.executable).parent / "errp"

import rig.lsl  # noqa: E402, F401  (LSLAPICFG before pylsl)


def _stats(values_s) -> dict:
    v = np.asarray(values_s, dtype=float) * 1e3
    if v.size == 0:
        return {"n": 0}
    return {
        "n": int(v.size),
        "p50_ms": round(float(np.percentile(v, 50)), 4),
        "p99_ms": round(float(np.percentile(v, 99)), 4),
        "max_ms": round(float(v.max()), 4),
        "mean_ms": round(float(v.mean()), 4),
    }


class _TimedSink:
    def __init__(self, sink):
        self.sink, self.name, self.times, self.cpu = sink, sink.name, [], []

    def send(self, sap, text, code, timestamp):
        from rig.lsl import local_clock

        t, c = local_clock(), time.thread_time()
        self.sink.send(sap, text, code, timestamp)
        self.times.append(local_clock() - t)
        self.cpu.append(time.thread_time() - c)

    def close(self):
        self.sink.close()


def offsets(display_kind: str, n_actions: int, interval: float, folder: Path) -> dict:
    """Part 1 for one display."""
    import pylsl

    from eeg.io import read_brainflow_csv, saps_from_raw
    from games.observed_agent import iter_observation
    from rig.acquisition import BrainFlowSource
    from rig.display import NullDisplay, PygameDisplay
    from rig.lsl import local_clock
    from rig.openvibe_tcp import TCPTaggingServer
    from rig.session import ObservationSession, SinkSettings

    if display_kind == "none":
        display = NullDisplay()
    else:
        display = PygameDisplay(fullscreen=False, size=(1280, 720), driver=display_kind)
    driver = getattr(display, "driver", "none")
    server = TCPTaggingServer(port=0).start()
    name = f"bench-display-markers-{uuid.uuid4().hex[:8]}"
    board_csv = folder / f"board_{display_kind}.csv"
    session = ObservationSession(
        BrainFlowSource("SYNTHETIC", stream_to=board_csv),
        folder / f"bench_{display_kind}_raw.fif",
        game="maze",
        display=display,
        sinks=SinkSettings(lsl_name=name, openvibe=f"127.0.0.1:{server.port}"),
    )
    from eeg.io.suffixes import MARKER_SIDECARS

    session.recorder.table_paths.append(board_csv.with_name(board_csv.stem + MARKER_SIDECARS[0]))
    session.sinks = [_TimedSink(s) for s in session.sinks]
    inlet = pylsl.StreamInlet(rig.lsl.resolve_stream(name=name, timeout=10))
    inlet.open_stream(timeout=10)
    present = []
    original = display.present

    def timed_present(frame, **kw):
        t = local_clock()
        onset = original(frame, **kw)
        present.append(onset - t)
        return onset

    display.present = timed_present
    received, stamps = [], []

    def read_markers():
        while len(stamps) < n_actions:
            sample, ts = inlet.pull_sample(timeout=0.5)
            if sample is not None:
                received.append(local_clock())
                stamps.append(ts)

    reader = threading.Thread(target=read_markers, daemon=True)
    reader.start()
    session.start()
    t0 = session.fixation("benchmark") + 1.0
    saps = [s for s, _ in itertools.islice(iter_observation("maze", seed=5), n_actions)]
    for i, sap in enumerate(saps):
        session.wait_until(t0 + i * interval)
        session.show(sap)
    reader.join(10)
    inlet.close_stream()
    path = session.close()
    tags = server.wait_for(n_actions, timeout=5)
    server.stop()
    onsets = np.array([m.onset for m in session.shown])
    from eeg.io import read_recording

    final = np.array([s.onset for s in saps_from_raw(read_recording(path))])
    board = np.array(
        [s.onset for s in saps_from_raw(read_brainflow_csv(board_csv, board="SYNTHETIC_BOARD"))]
    )
    clock = [local_clock() for _ in range(2001)]
    out = {
        "driver": driver,
        "vsync_requested": bool(getattr(display, "vsync", False)),
        "present": _stats(present),
        "stamp_after_flip": _stats(session.stamp_offsets()),
        "sinks_cpu": _stats(np.sum([s.cpu for s in session.sinks], axis=0)),
        "openvibe_arrival": _stats(np.array([t.arrival for t in tags]) - onsets),
        "lsl_receive": _stats(np.array(received) - onsets[: len(received)]),
        "lsl_timestamp_error_ms": float(np.abs(np.array(stamps) - onsets).max() * 1e3),
        "brainflow_row_lag": _stats(board - final),
        "clock_call": _stats(np.diff(clock)),
    }
    for sink in session.sinks:
        out[f"sink_{sink.name}"] = _stats(sink.times)
    return out


_PAGE = """<html><body style="margin:0;background:#f6f7fb">
<canvas id="c" width="640" height="640"></canvas><script>
const g = document.getElementById("c").getContext("2d", {alpha: false});
window.show = (k) => new Promise((resolve) => {
  g.fillStyle = k % 2 ? "#2866e6" : "#1eaa50";
  g.fillRect(0, 0, 640, 640);
  requestAnimationFrame((t1) => requestAnimationFrame((t2) =>
    resolve([performance.timeOrigin + t1, performance.timeOrigin + t2])));
});
</script></body></html>"""


def browser_page(n: int) -> dict:
    """The alternative not chosen: a local browser page that draws the frame on request.

    The rig asks the page (headless Debian Chromium under Playwright, over its DevTools
    connection, as a WebSocket would) to draw a frame; the page reports the time of the
    animation frame after the one it drew in (the first a freshly drawn canvas can be
    composited in: browsers have no "presented" event). In ms from the request: ``frame``
    (that animation frame) and ``reply`` (the answer back at the rig, the earliest a marker
    could be stamped with the page's own time).
    """
    from errp.testing import CHROMIUM, CHROMIUM_ARGS

    if not Path(CHROMIUM).exists():
        return {"error": f"no Chromium at {CHROMIUM}"}
    from playwright.sync_api import sync_playwright

    frame, reply = [], []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page()
            page.set_content(_PAGE)
            for k in range(n):
                sent = time.time()
                _, shown = page.evaluate("k => show(k)", k)
                back = time.time()
                frame.append(shown / 1e3 - sent)
                reply.append(back - sent)
                time.sleep(0.1)
        finally:
            browser.close()
    return {"frame": _stats(frame), "reply": _stats(reply), "chromium": CHROMIUM}


def _cpu_of(cmd: list[str], seconds: float, env: dict) -> dict:
    import psutil

    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    ps = psutil.Process(proc.pid)
    time.sleep(2.0)  # imports and set-up, not the steady state
    c0, w0 = ps.cpu_times(), time.monotonic()
    time.sleep(seconds)
    c1, w1 = ps.cpu_times(), time.monotonic()
    proc.terminate()
    try:
        proc.wait(20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    used = (c1.user - c0.user) + (c1.system - c0.system)
    return {"cpu_share_of_one_core": round(used / (w1 - w0), 4), "seconds": round(w1 - w0, 2)}


_BOARD_ONLY = """
import sys, time
import rig.lsl
from rig.acquisition import BrainFlowSource
s = BrainFlowSource("SYNTHETIC"); s.start()
try:
    while True:
        s.read(); time.sleep(0.01)
finally:
    s.stop()
"""


def cpu(seconds: float, folder: Path) -> dict:
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    common = ["--game", "maze", "--subject", "S01", "--pause", "1", "--interval", "1.5",
              "--n-actions", "100000", "--no-progress", "--overwrite"]  # fmt: skip
    tag = uuid.uuid4().hex[:8]
    res = {
        "observe_synthetic_dummy_display": _cpu_of(
            [
                str(ERRP),
                "rig",
                "observe",
                *common,
                "--display",
                "dummy",
                "--lsl-markers",
                f"bench-cpu-a-{tag}",
                "--out",
                str(folder / "cpu_a.fif"),
            ],
            seconds,
            env,
        ),  # fmt: skip
        "observe_synthetic_no_display": _cpu_of(
            [
                str(ERRP),
                "rig",
                "observe",
                *common,
                "--display",
                "none",
                "--lsl-markers",
                f"bench-cpu-b-{tag}",
                "--out",
                str(folder / "cpu_b.fif"),
            ],
            seconds,
            env,
        ),  # fmt: skip
        "reference_board_read_only": _cpu_of([sys.executable, "-c", _BOARD_ONLY], seconds, env),
    }
    # virtual subject + observe over LSL, each process measured
    import psutil

    vs = subprocess.Popen(
        [str(ERRP), "rig", "virtual-subject", "--subject", "S01", "--name", f"bench-vs-{tag}",
         "--markers", f"bench-vs-markers-{tag}"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
    )  # fmt: skip
    time.sleep(2.0)
    try:
        vs_ps = psutil.Process(vs.pid)
        v0 = vs_ps.cpu_times()
        w0 = time.monotonic()
        res["observe_lsl_virtual_subject"] = _cpu_of(
            [str(ERRP), "rig", "observe", *common, "--display", "dummy", "--board", "LSL",
             "--lsl-stream", f"bench-vs-{tag}", "--lsl-markers", f"bench-vs-markers-{tag}",
             "--out", str(folder / "cpu_c.fif")],
            seconds, env,
        )  # fmt: skip
        v1 = vs_ps.cpu_times()
        w1 = time.monotonic()
        res["virtual_subject_process"] = {
            "cpu_share_of_one_core": round(
                ((v1.user - v0.user) + (v1.system - v0.system)) / (w1 - w0), 4
            ),
            "seconds": round(w1 - w0, 2),
        }
    finally:
        vs.terminate()
        vs.wait(20)
    return res


def _driver_available(kind: str) -> bool:
    code = (
        "import os; os.environ['PYGAME_HIDE_SUPPORT_PROMPT'] = '1'; import pygame; "
        "pygame.display.init(); pygame.display.set_mode((64, 64))"
    )
    env = {**os.environ, "SDL_VIDEODRIVER": kind}
    return (
        subprocess.run([sys.executable, "-c", code], env=env, capture_output=True).returncode == 0
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer actions, shorter CPU runs")
    parser.add_argument("--interval", type=float, default=0.25, help="s between actions (part 1)")
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "rig_display.json"
    )
    args = parser.parse_args(argv)
    n_actions = 40 if args.quick else 150
    cpu_seconds = 8.0 if args.quick else 20.0
    res: dict = {
        "benchmark": "rig_display",
        "settings": {
            "n_actions": n_actions,
            "interval_s": args.interval,
            "cpu_seconds": cpu_seconds,
        },
        "offsets": {},
        "load_average_at_start": [round(x, 2) for x in os.getloadavg()],
    }
    with tempfile.TemporaryDirectory(prefix="bench-rig-display-") as tmp:
        folder = Path(tmp)
        for kind in ("dummy", "offscreen", "none"):
            if kind != "none" and not _driver_available(kind):
                res["offsets"][kind] = {"error": f"SDL has no {kind!r} video driver here"}
                continue
            res["offsets"][kind] = offsets(kind, n_actions, args.interval, folder)
            print(kind, json.dumps(res["offsets"][kind].get("stamp_after_flip")), flush=True)
        res["browser_page"] = browser_page(n_actions)
        res["cpu"] = cpu(cpu_seconds, folder)
    res["machine"] = {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "display": os.environ.get("DISPLAY") or "none (no screen on this machine)",
        "load_average_at_end": [round(x, 2) for x in os.getloadavg()],
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1, allow_nan=False), encoding="utf-8")
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
