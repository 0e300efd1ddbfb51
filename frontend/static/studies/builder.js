// The study builder's live preview: while staff type, the form is sent as a preview (never
// saved) and the "what participants will read" section is replaced by the server's.
const form = document.getElementById("study-builder");
let timer = null;
let sent = 0;

function placeholder() {
  let section = document.getElementById("builder-preview");
  if (!section) {
    section = Object.assign(document.createElement("section"), { id: "builder-preview", className: "card" });
    form.after(section);
  }
  return section;
}

async function refresh() {
  const mine = ++sent;
  const data = new FormData(form);
  data.set("preview", "1");
  data.delete("save");
  const response = await fetch(window.location.pathname, { method: "POST", body: data, credentials: "same-origin" });
  if (mine !== sent) return; // a newer edit is on its way
  const page = new DOMParser().parseFromString(await response.text(), "text/html");
  const fresh = page.getElementById("builder-preview");
  const section = placeholder();
  if (fresh) {
    section.replaceChildren(...fresh.childNodes);
  } else {
    const problems = [...page.querySelectorAll(".field-error")].map((e) => `${e.dataset.field}: ${e.textContent}`);
    section.replaceChildren(Object.assign(document.createElement("p"), {
      className: "error", textContent: `Preview waits for valid settings — ${problems.join("; ") || response.status}`,
    }));
  }
  section.dataset.updated = String(mine);
}

form.addEventListener("input", () => {
  clearTimeout(timer);
  timer = setTimeout(() => refresh().catch(() => {}), 600);
});
