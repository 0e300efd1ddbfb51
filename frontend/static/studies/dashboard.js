// The staff dashboard's live panel: polls the study's live counts every 5 s.

const panel = document.getElementById("live");

async function refresh() {
  try {
    const response = await fetch(panel.dataset.url, { credentials: "same-origin", cache: "no-store" });
    if (!response.ok) return;
    const counts = await response.json();
    for (const node of panel.querySelectorAll("[data-count]")) {
      const value = counts[node.dataset.count];
      if (value !== undefined) node.textContent = String(value);
    }
    panel.dataset.updated = String(Date.now());
  } catch (error) {
    // the next poll tries again
  }
}

if (panel) setInterval(refresh, 5000);
