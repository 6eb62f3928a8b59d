// Upload: drag-and-drop (or pick) trace files; per file an upload progress bar (XMLHttpRequest
// upload events), then the job's progress (polled), and the validation problems the API returns
// (problem+json errors: field, message, fix) listed next to the file.

import { get, uploadFile } from "../api.js";
import { browserTz, clear, el, fmt, fromLocalInput, problemList, progressBar, setProgress } from "../util.js";

// 52 bytes read "5.20e-5 MB": bytes, kB or MB with 3 significant digits (SI, 1 kB = 1000 B)
function fileSize(n) {
  if (n < 1e3) return `${n} B`;
  if (n < 1e6) return `${fmt(n / 1e3, 3)} kB`;
  return `${fmt(n / 1e6, 3)} MB`;
}

export function contentType(name) {
  const n = name.toLowerCase();
  if (n.endsWith(".parquet") || n.endsWith(".pq")) return "application/vnd.apache.parquet";
  if (n.endsWith(".gz")) return "application/gzip";
  if (n.endsWith(".csv") || n.endsWith(".txt")) return "text/csv";
  return null;
}

export async function render(view, _args, query, ctx) {
  const machines = await get("/api/v1/machines", null, { signal: ctx.signal }).catch(() => []);
  const mSel = el("select", { id: "upload-machine", "aria-label": "Machine" },
    ...machines.map((m) => el("option", { value: String(m.id), text: m.name, selected: String(m.id) === query.machine })));
  const kind = el("select", { id: "upload-kind", "aria-label": "Kind" },
    el("option", { value: "process", text: "process (estimate forces, damage)" }),
    el("option", { value: "identification", text: "identification (new drive model)" }),
    el("option", { value: "calibration", text: "calibration (known force: calibrates the drive model)" }));
  const torque = el("select", { id: "upload-torque", "aria-label": "Torque signal" },
    el("option", { value: "actual", text: "actual torque" }), el("option", { value: "setpoint", text: "torque setpoint" }));
  const side = el("select", { id: "upload-side", "aria-label": "Position side" },
    el("option", { value: "load", text: "load side (direct scale)" }), el("option", { value: "motor", text: "motor side (encoder)" }));
  const tool = el("input", { id: "upload-tool", type: "number", min: "0", max: "1000", step: "0.1", placeholder: "from file", "aria-label": "Tool length in mm" });
  const started = el("input", { id: "upload-start", type: "datetime-local", step: "1", "aria-label": "Recorded at (trace time 0)" });
  const input = el("input", { type: "file", id: "upload-input", multiple: true, accept: ".csv,.gz,.parquet", class: "visually-hidden" });
  const zone = el("div", { class: "dropzone", id: "dropzone", tabindex: "0", role: "button", "aria-label": "Drop trace files here or press to choose" },
    el("p", {}, el("b", { text: "Drop trace files here" }), " (CSV, gzip CSV, Parquet — v1 columns)"),
    el("p", {}, el("button", { type: "button", text: "Choose files…", onclick: () => input.click() })),
    input);
  const list = el("div", { id: "upload-list" });

  view.append(el("h1", { text: "Upload traces" }),
    el("div", { class: "card" },
      machines.length ? "" : el("p", { class: "error", text: "No machine exists yet: create one under Settings first." }),
      el("div", { class: "filters" },
        el("label", {}, "Machine", mSel), el("label", {}, "Kind", kind), el("label", {}, "Torque column holds", torque),
        el("label", {}, "Positions measured", side), el("label", {}, "Tool length (mm)", tool),
        el("label", {}, `Recorded at (${browserTz}; empty: now)`, started)),
      zone,
      el("p", { class: "muted small", text: "Each file is validated in full on the server; nothing is stored when a problem is found. Units: torque N·m, positions mm, time s." }),
      list));

  function addFile(file) {
    const ct = contentType(file.name);
    const upBar = progressBar(0);
    const jobBar = progressBar(0);
    const status = el("span", { class: "file-status", text: "uploading…" });
    const problems = el("div", { class: "file-problems" });
    const item = el("div", { class: "file-item", dataset: { name: file.name } },
      el("div", { class: "row spread" }, el("b", { text: file.name }), el("span", { class: "muted small", text: fileSize(file.size) })),
      el("div", { class: "grid two" }, el("label", {}, "Upload", upBar), el("label", {}, "Job", jobBar)),
      status, problems);
    list.prepend(item);
    if (!ct) {
      status.textContent = "rejected";
      problems.append(problemList({ message: `${file.name}: unknown file type`, errors: [{ field: "file", message: "not .csv, .csv.gz or .parquet", fix: "export the trace as CSV, gzip CSV or Parquet" }] }));
      item.dataset.state = "rejected";
      return;
    }
    const t0 = started.value ? fromLocalInput(started.value, browserTz) : null;
    const q = { kind: kind.value, torque_signal: torque.value, position_side: side.value, tool_length_mm: tool.value || undefined,
      start_time: t0 === null ? undefined : new Date(t0 * 1000).toISOString() };
    uploadFile(`/api/v1/machines/${mSel.value}/traces`, q, file, ct, (f) => setProgress(upBar, f, f >= 1 ? "done" : ""))
      .then(async (ans) => {
        status.textContent = `accepted: trace #${ans.trace_id}, job #${ans.job_id} ${ans.waits_for_job ? `(waits for job #${ans.waits_for_job})` : ""}`;
        item.dataset.state = "accepted";
        item.dataset.traceId = String(ans.trace_id);
        if (ans.warnings && ans.warnings.length) problems.append(el("p", { class: "muted small", text: `${ans.warnings.length} warning(s): ${ans.warnings.map((w) => w.message).join("; ")}` }));
        for (;;) {
          const j = await get(`/api/v1/jobs/${ans.job_id}`);
          setProgress(jobBar, j.status === "done" ? 1 : j.progress, j.status === "done" ? "done" : j.status === "failed" ? "failed" : "");
          status.textContent = `trace #${ans.trace_id}: job #${j.id} ${j.status}${j.error ? ` — ${j.error}` : ""}`;
          if (j.status === "done" || j.status === "failed") {
            item.dataset.state = j.status;
            if (j.status === "done") {
              status.append(" · ", el("a", { href: `#/machines/${j.machine_id}`, text: "open the machine" }), " · ", el("a", { href: `#/traces/${ans.trace_id}`, text: "open the trace" }));
            }
            break;
          }
          await new Promise((r) => setTimeout(r, 700));
        }
      })
      .catch((err) => {
        setProgress(upBar, 1, "failed");
        status.textContent = `rejected (HTTP ${err.status})`;
        item.dataset.state = "rejected";
        clear(problems).append(problemList(err));
      });
  }

  const take = (files) => { for (const f of files) addFile(f); };
  input.addEventListener("change", () => { take(input.files); input.value = ""; });
  zone.addEventListener("dragover", (e) => { e.preventDefault(); zone.classList.add("over"); });
  zone.addEventListener("dragleave", () => zone.classList.remove("over"));
  zone.addEventListener("drop", (e) => { e.preventDefault(); zone.classList.remove("over"); take(e.dataTransfer.files); });
  zone.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); input.click(); } });
}
