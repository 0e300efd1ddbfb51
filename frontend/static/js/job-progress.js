// Live job progress: follows ws/jobs/<id>/ and updates the page; reconnects with back-off.
const root = document.getElementById("job");
const jobId = root.dataset.jobId;
const $ = (id) => document.getElementById(id);

function formatEta(seconds, status) {
  // No estimate until the job has measured its rate (jobs.services.eta_from): say so.
  if (seconds == null || !isFinite(seconds)) return status === "running" ? "(time left: measuring)" : "";
  if (seconds < 90) return `about ${Math.round(seconds)} s left`;
  return `about ${Math.round(seconds / 60)} min left`;
}

function show(job) {
  $("job-status").textContent = job.status;
  $("job-message").textContent = job.message || "";
  $("job-eta").textContent = job.finished ? "" : formatEta(job.eta_seconds, job.status);
  $("job-progress").value = job.progress;
  $("job-percent").textContent = `${Math.round(job.progress * 100)} %`;
  $("job-log").textContent = job.log_tail || "";
  $("job-error").textContent = job.error || "";
  document.body.dataset.jobStatus = job.status;
  if (job.finished && !document.getElementById("job-result") && job.status === "succeeded") {
    window.location.reload(); // fetch the result section rendered by the server
  }
}

show(JSON.parse(document.getElementById("job-initial").textContent));
let delay = 500;
function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(`${scheme}://${location.host}/ws/jobs/${jobId}/`);
  socket.onopen = () => { delay = 500; };
  socket.onmessage = (event) => show(JSON.parse(event.data));
  socket.onclose = () => {
    if (document.body.dataset.jobStatus && ["succeeded", "failed", "cancelled"].includes(document.body.dataset.jobStatus)) return;
    setTimeout(connect, delay);
    delay = Math.min(delay * 2, 10000);
  };
}
connect();
