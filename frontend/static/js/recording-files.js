// Which dropped files make one recording, by the server's one table of recording files
// (eeg.io.suffixes, served at /recordings/file-formats.json): each format's endings, the
// partners it cannot be read without (BrainVision's .eeg and .vmrk, EEGLAB's .fdt), its
// optional side-cars (a CSV's <name>.markers.json), and a BIDS recording's _events.tsv /
// _channels.tsv. No rule is typed here; no DOM either (the upload page and the tests import it).

function lower(name) { return name.toLowerCase(); }
function an(label) { return `${/^[AEIOU]/.test(label) ? "an" : "a"} ${label}`; }

function longest(endings, name) {
  const low = lower(name);
  return endings.filter((e) => low.endsWith(e) && low.length > e.length)
    .sort((a, b) => b.length - a.length)[0] || "";
}

// The format whose main file `name` is, with the ending it matched: {format, ending} or null.
export function mainFormat(table, name) {
  let best = null;
  for (const format of table.formats) {
    const ending = longest(format.suffixes, name);
    if (ending && (!best || ending.length > best.ending.length)) best = { format, ending };
  }
  return best;
}

// The name without its recording or side-car ending ("a.markers.json" -> "a", "a_raw.fif.gz"
// -> "a_raw", "a.vmrk" -> "a"), lower case.
export function stem(table, name) {
  const sidecar = longest(table.formats.flatMap((f) => f.sidecars), name);
  const main = mainFormat(table, name);
  const ending = sidecar || (main ? main.ending : (lower(name).match(/\.[^.]+$/) || [""])[0]);
  return lower(name).slice(0, lower(name).length - ending.length);
}

// Group the dropped files into recordings: [{name, files, sidecar, kind, problem}]. `files`
// are the recording and its partners and BIDS side-cars (kind "zip" when more than one, sent
// as one zip), `sidecar` its marker code table (sent as the "markers" field).
export function groupFiles(files, table) {
  const taken = new Set();
  const groups = [];
  const byStem = (key) => files.filter((f) => !taken.has(f) && stem(table, f.name) === key);
  const mains = files.filter((f) => mainFormat(table, f.name));
  for (const main of mains) {
    const { format } = mainFormat(table, main.name);
    const key = stem(table, main.name);
    taken.add(main);
    const partners = [], missing = [];
    for (const partner of format.partners) {
      const found = byStem(key).find((f) => lower(f.name).endsWith(partner.suffix) && !mainFormat(table, f.name));
      if (found) { partners.push(found); taken.add(found); } else if (partner.required) missing.push(partner.suffix);
    }
    const sidecar = byStem(key).find((f) => format.sidecars.some((s) => lower(f.name).endsWith(s)));
    if (sidecar) taken.add(sidecar);
    if (key.endsWith(table.bids.eeg_suffix)) {
      const base = key.slice(0, key.length - table.bids.eeg_suffix.length);
      for (const file of files) {
        if (!taken.has(file) && table.bids.sidecars.some((s) => lower(file.name) === base + s)) {
          partners.push(file);
          taken.add(file);
        }
      }
    }
    const together = [main, ...partners];
    groups.push({
      name: main.name, files: together, sidecar, kind: together.length > 1 ? "zip" : "file",
      problem: missing.length
        ? `${an(format.label)} recording needs its ${[main.name.slice(key.length), ...format.partners.filter((p) => p.required).map((p) => p.suffix)].join(", ")} together; missing ${missing.join(", ")}`
        : "",
    });
  }
  for (const file of files) {
    if (!taken.has(file)) groups.push(leftOver(table, file, files));
  }
  return groups;
}

// A file that is no recording's main file: a part without its recording (refused here, with
// what is missing), or a file of no known format (the server says so).
function leftOver(table, file, files) {
  const low = lower(file.name), key = stem(table, file.name);
  const owner = table.formats.find((f) => f.partners.some((p) => low.endsWith(p.suffix)) && !mainFormat(table, file.name));
  const sidecarOf = table.formats.filter((f) => f.sidecars.some((s) => low.endsWith(s)));
  const bids = table.bids.sidecars.find((s) => low.endsWith(s));
  let problem = "";
  if (owner) {
    const parts = [owner.suffixes[0], ...owner.partners.filter((p) => p.required).map((p) => p.suffix)];
    const have = new Set(files.filter((f) => stem(table, f.name) === key).map((f) => parts.find((p) => lower(f.name).endsWith(p))));
    problem = `${an(owner.label)} recording needs its ${parts.join(", ")} together; missing ${parts.filter((p) => !have.has(p)).join(", ")}`;
  } else if (sidecarOf.length) {
    problem = `a marker side-car without its recording (${key}${sidecarOf.flatMap((f) => f.suffixes).join(" or ")}): drop them together`;
  } else if (bids) {
    problem = `a BIDS side-car without its recording (${low.slice(0, low.length - bids.length)}${table.bids.eeg_suffix}.…): drop them together`;
  }
  return { name: file.name, files: [file], kind: problem ? "sidecar" : "file", problem };
}

// The name the zip of a group is sent under: its main file's stem and the table's zip ending.
export function zipName(table, group) {
  const main = mainFormat(table, group.name);
  return group.name.slice(0, group.name.length - (main ? main.ending.length : 0)) + table.zip_suffix;
}
