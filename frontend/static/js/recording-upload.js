// Drag-and-drop upload of EEG sessions: one XHR per file (for upload progress), the server's
// validation verdict shown per file.
const form = document.getElementById("upload-form");
const zone = document.getElementById("drop-zone");
const input = document.getElementById("file-input");
const list = document.getElementById("upload-list");
const csrf = form.querySelector("input[name=csrfmiddlewaretoken]").value;

function row(file) {
  const item = document.createElement("li");
  item.innerHTML = `<span class="name"></span> <progress max="1" value="0"></progress> <span class="verdict">waiting</span>`;
  item.querySelector(".name").textContent = file.name;
  list.appendChild(item);
  return item;
}

function upload(file) {
  if (!form.reportValidity()) return;
  const item = row(file);
  const data = new FormData();
  data.append("file", file);
  data.append("subject", form.subject.value);
  data.append("game", form.game.value);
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
      verdict.innerHTML = `accepted: ${body.n_markers} markers, ${body.n_channels} channels — <a href="${body.url}">session ${body.id}</a>`;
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

zone.addEventListener("dragover", (event) => { event.preventDefault(); zone.classList.add("over"); });
zone.addEventListener("dragleave", () => zone.classList.remove("over"));
zone.addEventListener("drop", (event) => {
  event.preventDefault();
  zone.classList.remove("over");
  [...event.dataTransfer.files].forEach(upload);
});
input.addEventListener("change", () => { [...input.files].forEach(upload); input.value = ""; });
