// The study page: instructions -> practice -> instances (trials, then a survey each) ->
// saving -> completion. Everything is resumable: the position is derived from what is
// recorded (locally or on the server), so a reload continues at the first move not yet
// recorded. The completion redirect happens only after the server confirms it holds every
// move and every survey.

import { Api } from "./api.js";
import { MazeView } from "./maze.js";
import { Outbox, SessionStore, readPointer, writePointer } from "./store.js";
import { askSurvey } from "./survey.js";
import { FrameStats, environmentReport, measureRefresh } from "./timing.js";
import { recoverOpenMoves, runTrial } from "./trial.js";

const root = document.getElementById("study");
const slug = root.dataset.slug;
const entryUrl = root.dataset.entry;
const $ = (id) => document.getElementById(id);

function show(name) {
  for (const view of document.querySelectorAll(".view")) view.hidden = view.id !== `view-${name}`;
  root.dataset.view = name;
}

function paragraphs(container, text) {
  container.replaceChildren(
    ...text
      .split(/\n\s*\n/)
      .filter((p) => p.trim())
      .map((p) => Object.assign(document.createElement("p"), { textContent: p.trim() })),
  );
}

// "1 second", "0.5 seconds", "1.5 seconds"
const secondsText = (s) => `${s} second${s === 1 ? "" : "s"}`;

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

function fail(title, message, { link = true } = {}) {
  $("error-title").textContent = title;
  $("error-message").textContent = message;
  $("error-link").hidden = !link;
  $("error-link").href = entryUrl;
  show("error");
}

// Wait for the space bar (or the button) on a screen.
function waitForStart(button) {
  return new Promise((resolve) => {
    function done(event) {
      if (event.type === "keydown" && event.key !== " ") return;
      event.preventDefault();
      window.removeEventListener("keydown", done, true);
      button.removeEventListener("click", done);
      resolve();
    }
    window.addEventListener("keydown", done, true);
    button.addEventListener("click", done);
    button.focus({ preventScroll: true });
  });
}

function whenVisible() {
  if (document.visibilityState === "visible") return Promise.resolve();
  return new Promise((resolve) => {
    function check() {
      if (document.visibilityState !== "visible") return;
      document.removeEventListener("visibilitychange", check);
      resolve();
    }
    document.addEventListener("visibilitychange", check);
  });
}

// GET with retries: a participant who reloads while offline waits instead of failing.
async function getSession(api, resume) {
  for (let attempt = 0; ; attempt += 1) {
    try {
      const result = await api.get(`session${resume ? "?resume=1" : ""}`);
      if (result.status < 500 && result.status !== 429) return result;
    } catch (error) {
      // offline: try again
    }
    $("loading-message").textContent = "Connecting to the study server ...";
    await sleep(Math.min(15000, 1000 * 2 ** Math.min(attempt, 4)));
  }
}

class Study {
  constructor(api, data, pointer) {
    this.api = api;
    this.data = data;
    this.pointer = pointer;
    this.plan = data.plan;
    this.settings = data.study;
    this.keys = data.study.keys;
    this.store = new SessionStore(slug, data.session);
    this.store.mergeServer(data.progress);
    recoverOpenMoves(this.store);
    this.outbox = new Outbox(this.store, api, {
      onStatus: (status) => this.showSaveStatus(status),
      onFatal: (status, body) => this.fatal(status, body),
    });
    this.view = new MazeView($("maze"), data.maze);
    this.blinkMs = data.maze.blink_ms;
    window.addEventListener("resize", () => this.view.resize());
    for (const node of document.querySelectorAll(".key-correct")) node.textContent = this.keys.correct.toUpperCase();
    for (const node of document.querySelectorAll(".key-wrong")) node.textContent = this.keys.wrong.toUpperCase();
  }

  showSaveStatus(status) {
    const node = $("save-status");
    if (!status.unsent) {
      node.textContent = "All your answers are saved.";
      node.className = "save-status ok";
    } else if (status.failures) {
      node.textContent =
        "No connection to the server: your answers are kept on this computer and will be " +
        "sent as soon as the connection is back.";
      node.className = "save-status waiting";
    } else {
      node.textContent = `Saving ... (${status.unsent} to send)`;
      node.className = "save-status";
    }
    root.dataset.unsent = String(status.unsent);
  }

  fatal(status, body) {
    if (status === 409 && body && body.status === "completed") return; // already done
    if (status === 410) {
      fail("Session expired", "This session can no longer be continued.", { link: false });
    } else if (status === 401) {
      fail(
        "Session opened elsewhere",
        "This session was continued in another browser or tab. Please use that one, or open " +
          "the study link again.",
      );
    } else {
      fail("Something went wrong", `The server refused our data (${body && body.detail}).`);
    }
  }

  firstUndone(phase, instance, trial, moves) {
    for (let m = 0; m < moves.length; m += 1) {
      if (!this.store.isMoveDone(phase, instance, trial, m)) return m;
    }
    return null;
  }

  anyMainProgress() {
    return this.plan.instances.some((inst, i) =>
      inst.trials.some((moves, k) => moves.some((_, m) => this.store.isMoveDone("main", i, k, m))),
    );
  }

  add(record) {
    this.store.add(record);
    this.outbox.poke();
  }

  async start() {
    const refresh = await measureRefresh();
    this.add(environmentReport(refresh));
    this.outbox.flush();
    for (;;) {
      const finished = await this.flow();
      if (finished) return;
    }
  }

  async flow() {
    const n = this.plan.instances.length;
    const practiceStarted =
      this.plan.practice.length > 0 && this.firstUndone("practice", 0, 0, this.plan.practice) !== 0;
    const started = this.anyMainProgress() || practiceStarted || this.store.state.surveys.length > 0;
    if (!started) {
      paragraphs($("instructions-text"), this.settings.instructions_text);
      show("instructions");
      await waitForStart($("instructions-start"));
    } else {
      show("welcome-back");
      await waitForStart($("welcome-start"));
    }
    if (this.plan.practice.length && !this.anyMainProgress()) {
      if (this.firstUndone("practice", 0, 0, this.plan.practice) !== null) {
        await this.ready("Practice", "A few moves to get used to the keys. They do not count.");
        await this.trial("practice", 0, 0, this.plan.practice, this.settings.practice_interval_s);
      }
    }
    for (let i = 0; i < n; i += 1) {
      const instance = this.plan.instances[i];
      for (let k = 0; k < instance.trials.length; k += 1) {
        if (this.firstUndone("main", i, k, instance.trials[k]) === null) continue;
        await this.ready(
          `Part ${i + 1} of ${n} - trial ${k + 1} of ${instance.trials.length}`,
          `The agent makes a move every ${secondsText(instance.interval_s)}.`,
        );
        await this.trial("main", i, k, instance.trials[k], instance.interval_s);
      }
      if (!this.store.isSurveyDone(i)) {
        show("survey");
        const answers = await askSurvey(
          $("survey"),
          this.settings.survey_items,
          `Part ${i + 1} of ${n} (a move every ${instance.interval_s} s): a few questions`,
        );
        this.add({ type: "survey", instance: i, answers });
      }
    }
    return this.finish();
  }

  async ready(title, detail) {
    $("ready-title").textContent = title;
    $("ready-detail").textContent = detail;
    show("ready");
    await waitForStart($("ready-start"));
  }

  async trial(phase, instance, trial, moves, intervalS) {
    for (;;) {
      const start = this.firstUndone(phase, instance, trial, moves);
      if (start === null) return;
      const stats = new FrameStats();
      $("trial-title").textContent = $("ready-title").textContent;
      $("countdown").textContent = "";
      show("trial");
      const result = await runTrial({
        view: this.view,
        moves,
        startIndex: start,
        intervalMs: intervalS * 1000,
        leadInMs: this.settings.lead_in_s * 1000,
        phase,
        instance,
        trial,
        keys: this.keys,
        store: this.store,
        outbox: this.outbox,
        stats,
        blinkMs: this.blinkMs,
        onCountdown: (s) => {
          $("countdown").textContent = s > 0 ? `Starting in ${s} ...` : "";
        },
        onPressed: (kind) => {
          const node = $(kind === "correct" ? "legend-correct" : "legend-wrong");
          node.classList.remove("pressed");
          void node.offsetWidth;
          node.classList.add("pressed");
        },
      });
      const report = stats.report();
      const ms = (v) => Math.min(v, 60000); // a stalled tab must not make the record invalid
      this.add({
        type: "frames",
        scope: phase === "practice" ? "practice" : "instance",
        instance,
        trial,
        frames: report.frames,
        mean: ms(report.mean),
        sd: ms(report.sd),
        median: ms(report.median),
        p95: ms(report.p95),
        max: Math.min(report.max, 3600000),
        dropped: report.dropped,
        late_onsets: report.late_onsets,
        hidden: report.hidden,
      });
      if (result.completed) return;
      await whenVisible();
      show("paused");
      await waitForStart($("paused-start"));
    }
  }

  async finish() {
    show("saving");
    for (let attempt = 0; ; attempt += 1) {
      await this.outbox.drained();
      let result;
      try {
        result = await this.api.post("complete", {});
      } catch (error) {
        result = { status: 0, data: null };
      }
      if (result.status === 200) {
        this.done(result.data.completion);
        return true;
      }
      if (result.status === 409 && result.data && result.data.error === "incomplete") {
        // The server lacks something this browser never recorded (e.g. storage was cleared
        // on another device): fetch what it holds and show the missing moves again.
        const fresh = await getSession(this.api, false);
        if (fresh.status === 200) {
          this.store.resetFromServer(fresh.data.progress);
          const missing =
            this.plan.instances.some((inst, i) =>
              inst.trials.some((moves, k) => this.firstUndone("main", i, k, moves) !== null),
            ) || this.plan.instances.some((_, i) => !this.store.isSurveyDone(i));
          if (missing) return false; // run the flow again: it shows only what is missing
        }
      } else if (result.status === 409 || result.status === 410) {
        this.fatal(result.status, result.data);
        return true;
      }
      await sleep(Math.min(15000, 1000 * 2 ** Math.min(attempt, 4)));
    }
  }

  done(completion) {
    this.pointer.completed = true;
    writePointer(slug, this.pointer);
    showDone(completion, this.settings.completion_text, this.pointer);
  }
}

function showDone(completion, text, pointer) {
  paragraphs($("done-text"), text || "Your answers have been saved. You may close this page.");
  const extra = $("done-extra");
  extra.replaceChildren();
  show("done");
  root.dataset.completion = completion ? completion.kind : "none";
  if (!completion || completion.kind === "none") return;
  if (completion.kind === "prolific") {
    const code = document.createElement("p");
    code.textContent = `Your Prolific completion code is ${completion.code}. Taking you back to Prolific ...`;
    const link = Object.assign(document.createElement("a"), {
      href: completion.url,
      textContent: "Return to Prolific",
      className: "button primary",
    });
    extra.append(code, link);
    setTimeout(() => window.location.assign(completion.url), 1500);
  } else if (completion.kind === "mturk") {
    const form = Object.assign(document.createElement("form"), {
      method: "POST",
      action: completion.submit_url,
    });
    const fields = { assignmentId: pointer.assignmentId || "", completed: "1" };
    for (const [name, value] of Object.entries(fields)) {
      form.append(Object.assign(document.createElement("input"), { type: "hidden", name, value }));
    }
    const button = Object.assign(document.createElement("button"), {
      type: "submit",
      className: "primary",
      textContent: "Submit the HIT",
    });
    form.append(button);
    extra.append(form);
    setTimeout(() => form.submit(), 1000);
  } else if (completion.kind === "url") {
    const link = Object.assign(document.createElement("a"), {
      href: completion.url,
      textContent: "Continue",
      className: "button primary",
    });
    extra.append(link);
    setTimeout(() => window.location.assign(completion.url), 1500);
  }
}

async function main() {
  const fragment = new URLSearchParams(window.location.hash.slice(1));
  let pointer = readPointer(slug);
  if (fragment.get("t")) {
    pointer = {
      token: fragment.get("t"),
      assignmentId: fragment.get("a") || (pointer && pointer.assignmentId) || null,
    };
    writePointer(slug, pointer);
    history.replaceState(null, "", window.location.pathname + window.location.search);
  }
  if (!pointer || !pointer.token) {
    fail("No session here", "Please open the study from the link you were given.");
    return;
  }
  const api = new Api(root.dataset.api, pointer.token);
  const { status, data } = await getSession(api, true);
  if (status === 401) {
    fail(
      "Session not found",
      "This browser's session is no longer valid (it may have been continued elsewhere). " +
        "Please open the study link again.",
    );
    return;
  }
  if (status === 410) {
    fail("Session expired", "This session can no longer be continued.", { link: false });
    return;
  }
  if (status !== 200) {
    fail("Something went wrong", (data && data.detail) || `HTTP ${status}`);
    return;
  }
  pointer.session = data.session;
  writePointer(slug, pointer);
  for (const element of document.querySelectorAll(".resume-code")) {
    element.textContent = data.resume_code || "";
  }
  if (data.status === "completed") {
    // Remember it here too: the entry page then says "already completed", never "continue
    // where you left off", even when the completion itself was seen in another tab.
    pointer.completed = true;
    writePointer(slug, pointer);
    showDone(data.completion, data.study.completion_text, pointer);
    return;
  }
  const study = new Study(api, data, pointer);
  window.errpStudy = study; // for people debugging a study in the console
  await study.start();
}

main().catch((error) => {
  fail("Something went wrong", String(error));
  throw error;
});
