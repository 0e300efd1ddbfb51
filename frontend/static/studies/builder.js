// The study builder: structured editors for the maze and the survey (they write the JSON
// fields, which stay editable under "advanced"), the live preview beside the form (while
// staff type, the form is sent as a preview, never saved, and the preview section is
// replaced by the server's), and the preview's one playable trial.
import { MazeView } from "./maze.js";

const form = document.getElementById("study-builder");
let timer = null;
let sent = 0;

function el(tag, props = {}, children = []) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(props)) {
    if (name.startsWith("data-") || name === "aria-label") node.setAttribute(name, value);
    else node[name] = value;
  }
  for (const child of children) node.append(child);
  return node;
}

function changed(textarea) {
  textarea.dispatchEvent(new Event("input", { bubbles: true }));
}

// ------------------------------------------------------------------ the maze editor
function mazeEditor(host, textarea) {
  let maze = null;
  let mode = "wall";
  const grid = el("div", { className: "maze-grid", id: "maze-grid" });
  const problem = el("p", { className: "editor-error", id: "maze-editor-error" });
  const rows = el("input", { type: "number", min: 3, max: 30, id: "maze-rows" });
  const cols = el("input", { type: "number", min: 3, max: 30, id: "maze-cols" });
  const tools = el("div", { className: "maze-tools" });
  for (const [value, text] of [["wall", "wall / free"], ["start", "start"], ["target", "target"]]) {
    const radio = el("input", { type: "radio", name: "maze-mode", value, checked: value === mode });
    radio.addEventListener("change", () => { mode = value; });
    tools.append(el("label", {}, [radio, `click sets ${text}`]));
  }
  tools.append(el("label", {}, ["rows", rows]), el("label", {}, ["columns", cols]));
  host.replaceChildren(
    el("p", { className: "hint", textContent: "Click a cell: wall (dark) or free (white); choose start (S, blue) and target (T, green) with the buttons. The JSON below follows." }),
    tools, grid, problem,
  );

  function read() {
    try {
      const value = JSON.parse(textarea.value);
      if (!value || !Array.isArray(value.layout) || !value.layout.length) throw new Error("no layout");
      maze = { layout: value.layout.map(String), start: value.start || [0, 0], target: value.target || [0, 0] };
      problem.textContent = "";
      return true;
    } catch (error) {
      problem.textContent = `The JSON below cannot be shown as a maze (${error.message}); fix it there.`;
      return false;
    }
  }

  function write() {
    textarea.value = JSON.stringify(maze, null, 1);
    changed(textarea);
  }

  function draw() {
    const nRows = maze.layout.length;
    const nCols = maze.layout[0].length;
    rows.value = nRows;
    cols.value = nCols;
    grid.style.gridTemplateColumns = `repeat(${nCols}, 22px)`;
    const cells = [];
    for (let r = 0; r < nRows; r += 1) {
      for (let c = 0; c < nCols; c += 1) {
        const isStart = maze.start[0] === r && maze.start[1] === c;
        const isTarget = maze.target[0] === r && maze.target[1] === c;
        const free = maze.layout[r][c] === "1";
        const cell = el("button", {
          type: "button",
          className: isStart ? "start" : isTarget ? "target" : free ? "free" : "wall",
          textContent: isStart ? "S" : isTarget ? "T" : "",
          title: `row ${r}, column ${c}: ${isStart ? "start" : isTarget ? "target" : free ? "free" : "wall"}`,
        });
        cell.dataset.row = String(r);
        cell.dataset.col = String(c);
        cell.addEventListener("click", () => {
          if (mode === "start") maze.start = [r, c];
          else if (mode === "target") maze.target = [r, c];
          else {
            const line = maze.layout[r];
            maze.layout[r] = line.slice(0, c) + (line[c] === "1" ? "0" : "1") + line.slice(c + 1);
          }
          if (mode !== "wall") {  // start and target stand on free cells
            const line = maze.layout[r];
            maze.layout[r] = line.slice(0, c) + "1" + line.slice(c + 1);
          }
          draw();
          write();
        });
        cells.push(cell);
      }
    }
    grid.replaceChildren(...cells);
  }

  function resize() {
    const nRows = Math.max(3, Math.min(30, Number(rows.value) || 3));
    const nCols = Math.max(3, Math.min(30, Number(cols.value) || 3));
    const layout = [];
    for (let r = 0; r < nRows; r += 1) {
      const old = maze.layout[r] || "";
      layout.push((old + "0".repeat(nCols)).slice(0, nCols));
    }
    maze.layout = layout;
    draw();
    write();
  }
  rows.addEventListener("change", resize);
  cols.addEventListener("change", resize);
  textarea.addEventListener("input", (event) => { if (event.isTrusted && read()) draw(); });
  if (read()) draw();
}

// ------------------------------------------------------------------ the survey editor
const TYPES = { likert: "rating scale", yesno: "yes / no", choice: "one of several options", text: "free text" };

function surveyEditor(host, textarea) {
  let items = [];
  const list = el("div", { className: "survey-editor", id: "survey-editor" });
  const problem = el("p", { className: "editor-error", id: "survey-editor-error" });
  const add = el("button", { type: "button", textContent: "Add a question", id: "survey-add" });
  host.replaceChildren(list, add, problem);

  function read() {
    try {
      const value = JSON.parse(textarea.value);
      if (!Array.isArray(value)) throw new Error("not a list");
      items = value;
      problem.textContent = "";
      return true;
    } catch (error) {
      problem.textContent = `The JSON below cannot be shown as questions (${error.message}); fix it there.`;
      return false;
    }
  }

  function write() {
    textarea.value = JSON.stringify(items, null, 1);
    changed(textarea);
  }

  function field(labelText, input, onChange) {
    input.addEventListener("input", () => { onChange(input); write(); });
    return el("label", {}, [labelText, input]);
  }

  function draw() {
    list.replaceChildren(...items.map((item, index) => {
      const box = el("div", { className: "item" });
      box.dataset.index = String(index);
      const text = el("textarea", { rows: 2, value: item.text || "", "data-part": "text" });
      const key = el("input", { value: item.key || "", "data-part": "key", pattern: "[a-z][a-z0-9_]*" });
      const type = el("select", { name: `item-${index}-type` });
      for (const [value, label] of Object.entries(TYPES)) {
        type.append(el("option", { value, textContent: label, selected: item.type === value }));
      }
      type.addEventListener("change", () => {
        item.type = type.value;
        if (item.type === "likert") { item.min ??= 1; item.max ??= 7; item.labels ??= []; delete item.options; }
        else if (item.type === "choice") { item.options ??= ["first option", "second option"]; delete item.min; delete item.max; delete item.labels; }
        else { delete item.min; delete item.max; delete item.labels; delete item.options; }
        write();
        draw();
      });
      const row = el("div", { className: "row" }, [
        field("Short name (for the export)", key, (i) => { item.key = i.value; }),
        el("label", {}, ["Answer type", type]),
      ]);
      box.append(el("strong", { textContent: `Question ${index + 1}` }), field("Question text", text, (i) => { item.text = i.value; }), row);
      if (item.type === "likert") {
        const lo = el("input", { type: "number", value: item.min, "data-part": "min" });
        const hi = el("input", { type: "number", value: item.max, "data-part": "max" });
        const labels = el("input", { value: (item.labels || []).join(", "), "data-part": "labels" });
        box.append(el("div", { className: "row" }, [
          field("Lowest rating", lo, (i) => { item.min = Number(i.value); }),
          field("Highest rating", hi, (i) => { item.max = Number(i.value); }),
        ]), field("Labels of the scale's ends, comma-separated", labels, (i) => {
          item.labels = i.value.split(",").map((s) => s.trim()).filter(Boolean);
        }));
      } else if (item.type === "choice") {
        const options = el("textarea", { rows: 3, value: (item.options || []).join("\n"), "data-part": "options" });
        box.append(field("Options, one a line", options, (i) => {
          item.options = i.value.split("\n").map((s) => s.trim()).filter(Boolean);
        }));
      }
      const actions = el("div", { className: "item-actions" });
      const move = (delta) => {
        const to = index + delta;
        if (to < 0 || to >= items.length) return;
        [items[index], items[to]] = [items[to], items[index]];
        write();
        draw();
      };
      const up = el("button", { type: "button", textContent: "move up", disabled: index === 0 });
      const down = el("button", { type: "button", textContent: "move down", disabled: index === items.length - 1 });
      const remove = el("button", { type: "button", textContent: "remove" });
      up.addEventListener("click", () => move(-1));
      down.addEventListener("click", () => move(1));
      remove.addEventListener("click", () => { items.splice(index, 1); write(); draw(); });
      actions.append(up, down, remove);
      box.append(actions);
      return box;
    }));
  }

  add.addEventListener("click", () => {
    let n = items.length + 1;
    while (items.some((i) => i.key === `question_${n}`)) n += 1;
    items.push({ key: `question_${n}`, type: "likert", text: "", min: 1, max: 7, labels: [] });
    write();
    draw();
  });
  textarea.addEventListener("input", (event) => { if (event.isTrusted && read()) draw(); });
  if (read()) draw();
}

// ------------------------------------------------------------------ the playable trial
let playing = null;

function setupTrial() {
  const data = document.getElementById("preview-trial-data");
  const canvas = document.getElementById("preview-canvas");
  const button = document.getElementById("preview-play");
  const status = document.getElementById("preview-status");
  if (!data || !canvas || !button) return;
  const trial = JSON.parse(data.textContent);
  const view = new MazeView(canvas, trial.maze);
  canvas.style.width = "";
  canvas.style.height = "";
  button.addEventListener("click", () => {
    if (playing) playing.stop();
    playing = play(trial, view, status, button);
  });
}

function play(trial, view, status, button) {
  const keys = { [trial.keys.correct]: true, [trial.keys.wrong]: false };
  const labels = new Array(trial.moves.length).fill(null);
  let index = -1;
  let stopped = false;
  const timers = [];
  view.place(trial.maze.start);
  button.disabled = true;
  status.textContent = `Get ready: ${trial.keys.correct.toUpperCase()} = correct, ${trial.keys.wrong.toUpperCase()} = wrong`;
  const onKey = (event) => {
    const key = event.key.toLowerCase();
    if (!(key in keys) || index < 0 || labels[index] !== null) return;
    labels[index] = keys[key];
    event.preventDefault();
  };
  document.addEventListener("keydown", onKey);
  const finish = () => {
    document.removeEventListener("keydown", onKey);
    button.disabled = false;
    const right = labels.filter((label, i) => label !== null && label === trial.moves[i].correct).length;
    const answered = labels.filter((label) => label !== null).length;
    status.textContent = `Done: ${answered} of ${trial.moves.length} moves labelled, ${right} right.`;
    status.dataset.done = "1";
  };
  const step = () => {
    if (stopped) return;
    index += 1;
    if (index >= trial.moves.length) { finish(); return; }
    const move = trial.moves[index];
    const bump = move.from[0] === move.to[0] && move.from[1] === move.to[1];
    view.place(move.to, { blink: bump });
    if (bump) timers.push(setTimeout(() => view.place(move.to), 150));
    status.textContent = `Move ${index + 1} of ${trial.moves.length}`;
    timers.push(setTimeout(step, trial.interval_s * 1000));
  };
  delete status.dataset.done;
  timers.push(setTimeout(step, Math.min(trial.lead_in_s, 3) * 1000));
  return {
    stop() {
      stopped = true;
      timers.forEach(clearTimeout);
      document.removeEventListener("keydown", onKey);
      button.disabled = false;
    },
  };
}

// ------------------------------------------------------------------ the live preview
async function refresh() {
  const mine = ++sent;
  const data = new FormData(form);
  data.set("preview", "1");
  data.delete("save");
  const response = await fetch(window.location.pathname, { method: "POST", body: data, credentials: "same-origin" });
  if (mine !== sent) return; // a newer edit is on its way
  const page = new DOMParser().parseFromString(await response.text(), "text/html");
  const fresh = page.getElementById("builder-preview");
  const section = document.getElementById("builder-preview");
  if (playing) { playing.stop(); playing = null; }
  if (response.ok && fresh) {
    section.replaceChildren(...fresh.childNodes);
    setupTrial();
  } else {
    const problems = [...page.querySelectorAll(".field-error")].map((e) => `${e.dataset.field}: ${e.textContent}`);
    section.replaceChildren(el("p", {
      className: "error", textContent: `Preview waits for valid settings — ${problems.join("; ") || response.status}`,
    }));
  }
  section.dataset.updated = String(mine);
}

form.addEventListener("input", () => {
  clearTimeout(timer);
  timer = setTimeout(() => refresh().catch(() => {}), 600);
});

for (const [name, make] of [["maze", mazeEditor], ["survey_items", surveyEditor]]) {
  const host = document.getElementById(`editor-${name}`);
  const textarea = form.querySelector(`textarea[name=${name}]`);
  if (host && textarea) make(host, textarea);
}
setupTrial();
