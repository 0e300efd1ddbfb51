// Drag-and-drop upload of EEG sessions. The files of one drop are grouped into recordings by
// the server's one table of recording files (recording-files.js reads it from
// /recordings/file-formats.json): a recording with its partners (a BrainVision .vhdr/.vmrk/.eeg
// triplet, an EEGLAB .set and its .fdt, a BIDS recording and its events/channels side-cars) is
// zipped here (stored, no compression) and sent as one .zip; a recording with a marker side-car
// (a CSV's <name>.markers.json) sends it beside. Each recording gets its subject from its file
// name when the name carries one (sub-01, S01, P07), else the form's; its game from the form, or
// from its markers. One XHR per recording (for upload progress); the server's verdict is shown
// per recording.
import { groupFiles, zipName } from "./recording-files.js";

const form = document.getElementById("upload-form");
const zone = document.getElementById("drop-zone");
const input = document.getElementById("file-input");
const list = document.getElementById("upload-list");
const csrf = form.querySelector("input[name=csrfmiddlewaretoken]").value;

let tableRequest = null;
function fileTable() {  // fetched once per page, when the first files are dropped
  tableRequest ||= fetch("/recordings/file-formats.json", { credentials: "same-origin" }).then((r) => {
    if (!r.ok) throw new Error(`the table of recording files answered ${r.status}`);
    return r.json();
  });
  return tableRequest;
}

export function subjectFromName(name) {
  const base = name.replace(/\.[^.]*$/, "");
  const bids = base.match(/(?:^|[_-])sub-([A-Za-z0-9]{1,32})(?=[_.-]|$)/);
  if (bids) return bids[1];
  const token = base.split(/[_.\s-]+/).find((t) => /^[SsPp]\d{1,4}$/.test(t));
  return token ? token[0].toUpperCase() + token.slice(1) : "";
}

// A zip of the files, stored without compression (what the server unpacks; no library).
const CRC = new Uint32Array(256).map((_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});
function crc32(bytes) {
  let c = 0xffffffff;
  for (let i = 0; i < bytes.length; i++) c = CRC[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}
export async function storedZip(files) {
  const parts = [], central = [];
  let offset = 0;
  for (const file of files) {
    const data = new Uint8Array(await file.arrayBuffer());
    const name = new TextEncoder().encode(file.name);
    const crc = crc32(data);
    const local = new DataView(new ArrayBuffer(30));
    local.setUint32(0, 0x04034b50, true); local.setUint16(4, 20, true); local.setUint16(6, 0x0800, true);
    local.setUint32(14, crc, true); local.setUint32(18, data.length, true); local.setUint32(22, data.length, true);
    local.setUint16(26, name.length, true);
    const entry = new DataView(new ArrayBuffer(46));
    entry.setUint32(0, 0x02014b50, true); entry.setUint16(4, 20, true); entry.setUint16(6, 20, true);
    entry.setUint16(8, 0x0800, true); entry.setUint32(16, crc, true); entry.setUint32(20, data.length, true);
    entry.setUint32(24, data.length, true); entry.setUint16(28, name.length, true); entry.setUint32(42, offset, true);
    parts.push(local, name, data);
    central.push(entry, name);
    offset += 30 + name.length + data.length;
  }
  const size = central.reduce((n, p) => n + p.byteLength, 0);
  const end = new DataView(new ArrayBuffer(22));
  end.setUint32(0, 0x06054b50, true); end.setUint16(8, files.length, true); end.setUint16(10, files.length, true);
  end.setUint32(12, size, true); end.setUint32(16, offset, true);
  return new Blob([...parts, ...central, end], { type: "application/zip" });
}

function row(group, subject, game) {
  const item = document.createElement("li");
  item.innerHTML = `<span class="name"></span> <span class="meta"></span> <progress max="1" value="0"></progress> <span class="verdict">waiting</span>`;
  const parts = group.files.map((f) => f.name).concat(group.sidecar ? [group.sidecar.name] : []);
  item.querySelector(".name").textContent = parts.join(" + ");
  item.querySelector(".meta").textContent = `(subject ${subject || "?"}, ${game === "auto" ? "game from the markers" : game})`;
  list.appendChild(item);
  return item;
}

function refuse(item, message) {
  item.className = "rejected";
  item.dataset.status = "local";
  item.querySelector(".verdict").textContent = `not uploaded: ${message}`;
}

async function upload(group) {
  const subject = subjectFromName(group.name) || form.subject.value.trim();
  const game = form.game.value;
  const item = row(group, subject, game);
  if (group.problem) return refuse(item, group.problem);
  if (!subject) return refuse(item, "no subject: type a subject code above, or name the file like S01_maze.fif");
  if (!new RegExp(`^(?:${form.subject.pattern})$`, "v").test(subject)) {
    return refuse(item, `subject ${subject} is not a code of 1-32 letters, digits, '_' or '-'`);
  }
  const data = new FormData();
  if (group.kind === "zip") {
    data.append("file", await storedZip(group.files), zipName(await fileTable(), group));
  } else {
    data.append("file", group.files[0]);
  }
  if (group.sidecar) data.append("markers", group.sidecar);
  data.append("subject", subject);
  data.append("game", game);
  // a dataset's own events: which are errors, which correct, its task (issue 22)
  for (const name of ["error_events", "correct_events", "task"]) {
    const value = form[name] ? form[name].value.trim() : "";
    if (value) data.append(name, value);
  }
  if (form.simulated && form.simulated.checked) data.append("simulated", "true");
  const xhr = new XMLHttpRequest();
  xhr.open("POST", "/api/recordings/");
  xhr.setRequestHeader("X-CSRFToken", csrf);
  xhr.upload.onprogress = (event) => {
    if (event.lengthComputable) item.querySelector("progress").value = event.loaded / event.total;
  };
  xhr.onload = () => {
    const verdict = item.querySelector(".verdict");
    let body = {};
    try { body = JSON.parse(xhr.responseText); } catch { body = { message: xhr.statusText }; }
    if (xhr.status === 201) {
      item.className = "accepted";
      verdict.innerHTML = `accepted: ${body.n_markers} markers, ${body.n_channels} channels, ${body.task}${body.simulated ? " (simulated)" : ""} — <a href="${body.url}">session ${body.id}</a>`;
    } else {
      item.className = "rejected";
      verdict.textContent = `rejected (${xhr.status}): ${body.message || body.error}`;
      if (Number.isInteger(body.recording)) {  // a duplicate the caller may see: link it
        const link = Object.assign(document.createElement("a"), {
          href: `/recordings/${body.recording}/`,
          textContent: `open recording ${body.recording}`,
        });
        verdict.append(" — ", link);
      }
    }
    item.dataset.status = String(xhr.status);
  };
  xhr.onerror = () => { item.className = "rejected"; item.querySelector(".verdict").textContent = "network error: not uploaded"; };
  xhr.send(data);
}

function take(files) {
  const dropped = [...files];
  fileTable().then((table) => groupFiles(dropped, table).forEach(upload)).catch((error) => {
    for (const file of dropped) refuse(row({ name: file.name, files: [file] }, "", form.game.value), String(error.message || error));
  });
}

zone.addEventListener("dragover", (event) => { event.preventDefault(); zone.classList.add("over"); });
zone.addEventListener("dragleave", () => zone.classList.remove("over"));
zone.addEventListener("drop", (event) => {
  event.preventDefault();
  zone.classList.remove("over");
  take(event.dataTransfer.files);
});
input.addEventListener("change", () => { take(input.files); input.value = ""; });
