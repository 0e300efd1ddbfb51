// Local-first storage and the outbox of a study session.
//
// Every record (a move with its response, a survey, a timing report) is written to
// localStorage before anything is sent, numbered with a per-session sequence number, and
// sent in numbered batches. A batch that is not acknowledged is re-sent with the same number
// and the same records (the server de-duplicates), with exponential back-off; a reload
// re-sends what was in flight. Records leave localStorage only once the server has
// acknowledged them.

const PREFIX = "errp-study";
export const FLUSH_COUNT = 10; // send once this many records wait ...
export const FLUSH_MS = 5000; // ... or the oldest has waited this long (they are safe here)
export const MAX_BATCH = 100;
const BACKOFF_MIN_MS = 1000;
const BACKOFF_MAX_MS = 15000;

function storage() {
  try {
    const probe = `${PREFIX}:probe`;
    window.localStorage.setItem(probe, "1");
    window.localStorage.removeItem(probe);
    return window.localStorage;
  } catch (error) {
    return null; // storage disabled: keep everything in memory (and tell the server)
  }
}

export function pointerKey(slug) {
  return `${PREFIX}:${slug}:current`;
}

export function readPointer(slug) {
  const store = storage();
  if (!store) return null;
  try {
    return JSON.parse(store.getItem(pointerKey(slug)) || "null");
  } catch (error) {
    return null;
  }
}

export function writePointer(slug, pointer) {
  const store = storage();
  if (store) store.setItem(pointerKey(slug), JSON.stringify(pointer));
}

export class SessionStore {
  constructor(slug, sessionId) {
    this.key = `${PREFIX}:${slug}:${sessionId}`;
    this.backend = storage();
    this.persistent = Boolean(this.backend);
    this.persistTimer = null;
    const saved = this.load();
    this.state = Object.assign(
      {
        nextSeq: 1,
        nextBatch: 1,
        records: [], // not yet acknowledged, in seq order
        inflight: null, // {batch, seqs}: the batch being sent (re-sent as is after a reload)
        done: [], // natural keys of recorded moves: "phase:instance:trial:move"
        surveys: [], // instances whose survey is recorded
        open: null, // the move on screen (its response window is still open)
        rejected: [], // records the server refused as invalid (kept for the record)
      },
      saved || {},
    );
    this.doneSet = new Set(this.state.done);
    // A reload or a closed tab must not lose a write that was still waiting for its turn.
    window.addEventListener("pagehide", () => this.persistNow());
  }

  load() {
    if (!this.backend) return null;
    try {
      return JSON.parse(this.backend.getItem(this.key) || "null");
    } catch (error) {
      return null;
    }
  }

  persistNow() {
    if (this.persistTimer) {
      clearTimeout(this.persistTimer);
      this.persistTimer = null;
    }
    if (!this.backend) return;
    this.state.done = Array.from(this.doneSet);
    try {
      this.backend.setItem(this.key, JSON.stringify(this.state));
    } catch (error) {
      this.persistent = false; // quota: carry on in memory, the outbox still sends
    }
  }

  // Coalesce writes, and keep them out of the frame that shows a move.
  persistSoon() {
    if (this.persistTimer) return;
    this.persistTimer = setTimeout(() => this.persistNow(), 0);
  }

  mergeServer(progress) {
    this.state.nextSeq = Math.max(this.state.nextSeq, progress.next_seq);
    this.state.nextBatch = Math.max(this.state.nextBatch, progress.next_batch);
    for (const [unit, moves] of Object.entries(progress.held)) {
      for (const move of moves) this.doneSet.add(`${unit}:${move}`);
    }
    for (const instance of progress.surveys) {
      if (!this.state.surveys.includes(instance)) this.state.surveys.push(instance);
    }
    this.persistNow();
  }

  // The server's word is final: done = what it holds + what waits here to be sent.
  resetFromServer(progress) {
    this.doneSet = new Set();
    this.state.surveys = [];
    for (const record of this.state.records) {
      if (record.type === "move") {
        this.doneSet.add(`${record.phase}:${record.instance}:${record.trial}:${record.move}`);
      } else if (record.type === "survey") {
        this.state.surveys.push(record.instance);
      }
    }
    this.mergeServer(progress);
  }

  isMoveDone(phase, instance, trial, move) {
    return this.doneSet.has(`${phase}:${instance}:${trial}:${move}`);
  }

  isSurveyDone(instance) {
    return this.state.surveys.includes(instance);
  }

  add(record) {
    const full = Object.assign({ seq: this.state.nextSeq }, record);
    this.state.nextSeq += 1;
    this.state.records.push(full);
    if (full.type === "move") {
      this.doneSet.add(`${full.phase}:${full.instance}:${full.trial}:${full.move}`);
    } else if (full.type === "survey" && !this.state.surveys.includes(full.instance)) {
      this.state.surveys.push(full.instance);
    }
    this.persistSoon();
    return full;
  }

  setOpen(open) {
    this.state.open = open;
    this.persistSoon();
  }

  unsentCount() {
    return this.state.records.length;
  }

  // The batch to send: the one in flight again, or a new one.
  nextBatch() {
    if (this.state.inflight) {
      const seqs = new Set(this.state.inflight.seqs);
      const records = this.state.records.filter((r) => seqs.has(r.seq));
      if (records.length) return { batch: this.state.inflight.batch, records };
      this.state.inflight = null;
    }
    if (!this.state.records.length) return null;
    const records = this.state.records.slice(0, MAX_BATCH);
    this.state.inflight = { batch: this.state.nextBatch, seqs: records.map((r) => r.seq) };
    this.state.nextBatch += 1;
    this.persistNow();
    return { batch: this.state.inflight.batch, records };
  }

  acknowledge(seqs) {
    const acked = new Set(seqs);
    this.state.records = this.state.records.filter((r) => !acked.has(r.seq));
    this.state.inflight = null;
    this.persistNow();
  }

  reject(seq, reason) {
    const record = this.state.records.find((r) => r.seq === seq);
    this.state.records = this.state.records.filter((r) => r.seq !== seq);
    this.state.inflight = null;
    if (record) this.state.rejected.push({ record, reason });
    this.persistNow();
  }
}

// Sends the store's records: batches on a count/time trigger, retries with back-off.
export class Outbox {
  constructor(store, api, { onStatus = () => {}, onFatal = () => {} } = {}) {
    this.store = store;
    this.api = api;
    this.onStatus = onStatus;
    this.onFatal = onFatal;
    this.sending = false;
    this.timer = null;
    this.failures = 0;
    this.stopped = false;
    this.waiters = [];
    window.addEventListener("online", () => this.flush());
    document.addEventListener("visibilitychange", () => {
      if (document.visibilityState === "hidden") this.flush({ keepalive: true });
    });
    window.addEventListener("pagehide", () => this.flush({ keepalive: true }));
  }

  // Called after each new record.
  poke() {
    if (this.store.unsentCount() >= FLUSH_COUNT) {
      this.flush();
    } else if (!this.timer && !this.sending) {
      this.timer = setTimeout(() => this.flush(), FLUSH_MS);
    }
  }

  drained() {
    if (!this.store.unsentCount()) return Promise.resolve();
    const promise = new Promise((resolve) => this.waiters.push(resolve));
    this.flush();
    return promise;
  }

  status() {
    return {
      unsent: this.store.unsentCount(),
      failures: this.failures,
      sending: this.sending,
    };
  }

  schedule(delay) {
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.flush(), delay);
  }

  async flush({ keepalive = false } = {}) {
    if (this.stopped || this.sending) return;
    clearTimeout(this.timer);
    this.timer = null;
    const batch = this.store.nextBatch();
    if (!batch) {
      this.resolveWaiters();
      return;
    }
    this.sending = true;
    this.onStatus(this.status());
    let result;
    try {
      result = await this.api.post("records", batch, { keepalive });
    } catch (error) {
      result = { status: 0, data: { error: "network", detail: String(error) } };
    }
    this.sending = false;
    const { status, data } = result;
    if (status === 200) {
      this.failures = 0;
      this.store.acknowledge(data.acked);
      this.onStatus(this.status());
      if (this.store.unsentCount() >= FLUSH_COUNT || this.waiters.length) {
        this.flush();
      } else if (this.store.unsentCount()) {
        this.schedule(FLUSH_MS);
      } else {
        this.resolveWaiters();
      }
      return;
    }
    if (status === 400 && data && /^records\[(\d+)\]/.test(data.field || "")) {
      // A record the server will never take (a bug, not the network): set it aside.
      const index = Number(/^records\[(\d+)\]/.exec(data.field)[1]);
      this.store.reject(batch.records[index].seq, data);
      this.flush();
      return;
    }
    if (status === 401 || status === 409 || status === 410 || status === 400 || status === 413) {
      this.stopped = true;
      this.onFatal(status, data);
      return;
    }
    // Offline, a server error or a rate limit: try again later with the same batch.
    this.failures += 1;
    const retryAfter = data && data.retry_after ? data.retry_after * 1000 : 0;
    const backoff = Math.min(BACKOFF_MAX_MS, BACKOFF_MIN_MS * 2 ** (this.failures - 1));
    const delay = Math.max(retryAfter, backoff * (0.5 + Math.random() / 2));
    this.onStatus(Object.assign(this.status(), { retryIn: delay }));
    this.schedule(delay);
  }

  resolveWaiters() {
    const waiters = this.waiters;
    this.waiters = [];
    for (const resolve of waiters) resolve();
  }
}
