// The job start form: choosing a kind puts that kind's example settings in the box and opens
// its description, unless the box holds something typed by hand (never thrown away).
const kind = document.getElementById("job-kind");
const box = document.getElementById("job-settings");
const examples = JSON.parse(document.getElementById("job-examples").textContent);

function isAnExample(text) {
  return Object.values(examples).some((example) => example.trim() === text.trim());
}

kind.addEventListener("change", () => {
  if (isAnExample(box.value) || box.value.trim() === "" || box.value.trim() === "{}") {
    box.value = examples[kind.value];
  }
  for (const details of document.querySelectorAll("details.kind-settings")) {
    details.open = details.id === `settings-${kind.value}`;
  }
});
