// The resume page: in the browser that started the session, its token (kept in localStorage
// by the study page) goes with the form, so continuing needs no code here. Elsewhere the
// participant types the resume code their study page shows.
import { readPointer } from "./store.js";

const form = document.getElementById("resume-form");
if (form) {
  const pointer = readPointer(form.dataset.slug);
  if (pointer && pointer.token) form.elements.token.value = pointer.token;
}
