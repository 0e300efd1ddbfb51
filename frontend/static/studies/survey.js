// The questionnaire after each instance, built from the study's survey items.

function element(tag, attributes = {}, children = []) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attributes)) {
    if (name === "text") node.textContent = value;
    else node.setAttribute(name, value);
  }
  for (const child of children) node.append(child);
  return node;
}

function radio(name, value, label) {
  const input = element("input", { type: "radio", name, value: String(value) });
  return element("label", { class: "option" }, [input, element("span", { text: label })]);
}

function itemFieldset(item, index) {
  const name = `q-${item.key}`;
  const fieldset = element("fieldset", { class: `item item-${item.type}`, "data-key": item.key });
  fieldset.append(element("legend", { text: `${index + 1}. ${item.text}` }));
  const options = element("div", { class: "options" });
  if (item.type === "likert") {
    const labels = item.labels || [];
    const span = item.max - item.min;
    for (let v = item.min; v <= item.max; v += 1) {
      let label = String(v);
      if (labels.length === span + 1) label = `${v} ${labels[v - item.min]}`;
      else if (labels.length === 2 && v === item.min) label = `${v} (${labels[0]})`;
      else if (labels.length === 2 && v === item.max) label = `${v} (${labels[1]})`;
      options.append(radio(name, v, label));
    }
  } else if (item.type === "yesno") {
    options.append(radio(name, "yes", "Yes"), radio(name, "no", "No"));
  } else if (item.type === "choice") {
    for (const option of item.options) options.append(radio(name, option, option));
  } else {
    options.append(element("textarea", { name, rows: "3", maxlength: "2000" }));
  }
  fieldset.append(options);
  return fieldset;
}

function readAnswer(form, item) {
  const name = `q-${item.key}`;
  if (item.type === "text") {
    const value = form.elements[name].value.trim();
    return value ? value : null;
  }
  const checked = form.querySelector(`input[name="${name}"]:checked`);
  if (!checked) return undefined;
  if (item.type === "likert") return Number(checked.value);
  if (item.type === "yesno") return checked.value === "yes";
  return checked.value;
}

// Show the survey in `container`; resolves with {item_key: value} once every item is answered.
export function askSurvey(container, items, heading) {
  container.replaceChildren();
  const form = element("form", { class: "survey", novalidate: "" });
  form.append(element("h2", { text: heading }));
  items.forEach((item, index) => form.append(itemFieldset(item, index)));
  const message = element("p", { class: "error", role: "alert" });
  const button = element("button", { type: "submit", class: "primary", text: "Continue" });
  form.append(message, button);
  container.append(form);
  return new Promise((resolve) => {
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      const answers = {};
      const missing = [];
      for (const item of items) {
        const value = readAnswer(form, item);
        form.querySelector(`[data-key="${item.key}"]`).classList.toggle("missing", value === undefined);
        if (value === undefined) missing.push(item);
        else if (value !== null) answers[item.key] = value;
      }
      if (missing.length) {
        message.textContent = "Please answer every question.";
        return;
      }
      button.disabled = true;
      resolve(answers);
    });
  });
}
