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

// The task is judged with two keys. A phone or a tablet without a keyboard cannot take it:
// say so before consent, rather than after a participant has agreed and waited for moves.
// A touch device with a keyboard attached (its fine pointer, or the participant's word)
// may go on.
export function keyboardLikely(media = window.matchMedia.bind(window), touchPoints = navigator.maxTouchPoints) {
  const touchOnly = media("(pointer: coarse)").matches && !media("(any-pointer: fine)").matches;
  return !(touchOnly && touchPoints > 0);
}

const form = document.getElementById("consent-form");
const warning = document.getElementById("needs-keyboard");
if (warning && form && !form.hidden && !keyboardLikely()) {
  warning.hidden = false;
  form.querySelectorAll("button[value=accept]").forEach((b) => { b.disabled = true; });
  document.getElementById("has-keyboard").addEventListener("click", () => {
    warning.hidden = true;
    form.querySelectorAll("button[value=accept]").forEach((b) => { b.disabled = false; });
  });
}
