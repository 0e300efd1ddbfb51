// The consent page of an anonymous link: a browser that already has a session of this study
// continues it instead of starting a second one (crowd links are checked on the server).

import { readPointer } from "./store.js";

const root = document.getElementById("entry");
const pointer = readPointer(root.dataset.slug);
if (pointer && pointer.token && root.dataset.source === "anonymous") {
  const notice = document.getElementById("existing-session");
  const form = document.getElementById("consent-form");
  if (pointer.completed) {
    notice.querySelector(".completed").hidden = false;
    form.hidden = true;
  } else {
    notice.querySelector(".in-progress").hidden = false;
  }
  notice.hidden = false;
}
