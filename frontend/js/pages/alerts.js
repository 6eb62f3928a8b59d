// Alerts: list with filters (status, machine, kind), acknowledge / resolve (maintainer, admin),
// and the evidence of one alert with its chart (the bearing's load or s0 around the event).

import { canMaintain, get, post } from "../api.js";
import { PALETTE, breakGaps, emptyNote, ensurePlotly, envelope, plot, timeLayout } from "../charts.js";
import { clear, el, fmt, fmtIso, fmtTime, parseHash, problemList, setQuery, statusBadge, toPlotTimes, toast, tzOf } from "../util.js";

const KINDS = ["residual_life", "survival", "static_safety", "damage_rate", "estimation_health", "no_data"];
const LIFECYCLE = { open: "critical", acknowledged: "warning", resolved: "ok" };
const UNITS = { residual_life: "h", survival: "", static_safety: "", damage_rate: "× median", estimation_health: "N", no_data: "s" };

function lifecycleBadge(status) {
  const b = statusBadge(LIFECYCLE[status] || "no-data");
  b.lastChild.textContent = status;
  if (b.lastChild.className === "visually-hidden") b.lastChild.className = "";
  b.title = status;
  return b;
}

export async function render(view, _args, query, ctx) {
  await ensurePlotly();
  const machines = await get("/api/v1/machines", null, { signal: ctx.signal }).catch(() => []);
  const byId = Object.fromEntries(machines.map((m) => [m.id, m]));
  const st = { status: query.status ?? "active", machine: query.machine_id || "", kind: query.kind || "", selected: query.alert ? Number(query.alert) : null };
  const statusSel = el("select", { id: "alerts-status", "aria-label": "Status" },
    ...[["active", "active (open + acknowledged)"], ["open", "open"], ["acknowledged", "acknowledged"], ["resolved", "resolved"], ["", "all"]]
      .map(([v, t]) => el("option", { value: v, text: t, selected: v === st.status })));
  const mSel = el("select", { id: "alerts-machine", "aria-label": "Machine" }, el("option", { value: "", text: "all machines" }),
    ...machines.map((m) => el("option", { value: String(m.id), text: m.name, selected: String(m.id) === st.machine })));
  const kSel = el("select", { id: "alerts-kind", "aria-label": "Kind" }, el("option", { value: "", text: "all kinds" }),
    ...KINDS.map((k) => el("option", { value: k, text: k.replace(/_/g, " "), selected: k === st.kind })));
  const tbody = el("tbody", { id: "alerts-body" });
  const detail = el("div", { class: "card", id: "alert-detail" }, el("p", { class: "muted", text: "Select an alert to see its evidence." }));
  view.append(el("h1", { text: "Alerts" }),
    el("div", { class: "card" }, el("div", { class: "filters" },
      el("label", {}, "Status", statusSel), el("label", {}, "Machine", mSel), el("label", {}, "Kind", kSel)),
    el("div", { class: "table-wrap" }, el("table", { id: "alerts-table" }, el("thead", {}, el("tr", {},
      el("th", { text: "Status" }), el("th", { text: "Opened" }), el("th", { text: "Machine" }), el("th", { text: "Bearing" }),
      el("th", { text: "Rule" }), el("th", { text: "Message" }), el("th", { class: "num", text: "Value" }), el("th", { class: "num", text: "Threshold" }),
      el("th", { text: "Actions" }))), tbody))),
    detail);

  async function act(a, what) {
    try {
      const upd = await post(`/api/v1/alerts/${a.id}/${what}`);
      toast(`Alert #${a.id} ${what === "acknowledge" ? "acknowledged" : "resolved"}`);
      last = last.map((x) => (x.id === upd.id ? upd : x));
      draw();
      load().catch(() => {});
    } catch (e) { toast(e.message, true); }
  }

  let last = [];
  async function load() {
    const q = { status: st.status || undefined, machine_id: st.machine || undefined, kind: st.kind || undefined, limit: 200 };
    last = await get("/api/v1/alerts", q, { signal: ctx.signal });
    draw();
  }

  function draw() {
    clear(tbody);
    for (const a of last) {
      const tz = tzOf(byId[a.machine_id]);
      const actions = el("td", {});
      if (canMaintain()) {
        if (a.status === "open") actions.append(el("button", { type: "button", class: "ack", text: "Acknowledge", onclick: (e) => { e.stopPropagation(); act(a, "acknowledge"); } }), " ");
        if (a.status !== "resolved") actions.append(el("button", { type: "button", class: "resolve", text: "Resolve", onclick: (e) => { e.stopPropagation(); act(a, "resolve"); } }));
      }
      const tr = el("tr", { class: "clickable", dataset: { id: String(a.id), status: a.status }, onclick: () => { st.selected = a.id; setQuery({ alert: a.id }); show(a); } },
        el("td", {}, lifecycleBadge(a.status)), el("td", { text: fmtIso(a.opened_at, tz) }),
        el("td", {}, el("a", { href: `#/machines/${a.machine_id}`, text: a.machine_name || `#${a.machine_id}` })),
        el("td", { text: a.bearing || "–" }), el("td", { text: `${a.rule_name || a.rule_id} (${a.kind.replace(/_/g, " ")})` }),
        el("td", { text: a.message }), el("td", { class: "num", text: `${fmt(a.value, 4)} ${UNITS[a.kind] || ""}` }),
        el("td", { class: "num", text: `${fmt(a.threshold, 4)} ${UNITS[a.kind] || ""}` }), actions);
      tbody.append(tr);
    }
    if (!last.length) tbody.append(el("tr", {}, el("td", { colspan: "9", class: "muted", text: "No alerts match." })));
    const sel = last.find((a) => a.id === st.selected);
    if (sel && !detail.dataset.shown) show(sel);
    document.body.dataset.alertsLoaded = String(last.length);
  }

  // evidence keys (alerts.evaluate) as a planner reads them; the raw key stays in the tooltip
  const EVIDENCE_LABELS = { trace_id: "trace", t_from: "data from", t_to: "data to", t: "time of the value",
    fr_n: "radial load Fr", fa_n: "axial load Fa", value: "value", threshold: "threshold", rule: "rule",
    damage: "damage D", damage_rate_per_hour: "damage rate", residual_life_hours: "residual life",
    survival_probability: "survival probability", last_data_trace: "last trace", resolution: "resolution note" };

  async function show(a) {
    detail.dataset.shown = String(a.id);
    const tz = tzOf(byId[a.machine_id]);
    const ev = a.evidence || {};
    const chart = el("div", { class: "chart", id: "chart-evidence" });
    const unit = (k) => (k.endsWith("_n") ? " N" : k.endsWith("_hours") ? " h" : k.endsWith("_s") ? " s" : k.endsWith("_per_hour") ? " 1/h" : "");
    const facts = Object.entries(ev).filter(([k]) => !["chart"].includes(k)).map(([k, v]) => el("tr", {},
      el("th", { title: k, text: EVIDENCE_LABELS[k] || k.replace(/_/g, " ") }), el("td", { text: typeof v === "number" ? (k.startsWith("t") && v > 1e9 ? fmtTime(v, tz) : `${fmt(v, 5)}${unit(k)}`) : typeof v === "object" ? JSON.stringify(v) : String(v) })));
    clear(detail).append(el("div", { class: "row spread" }, el("h2", { text: `Alert #${a.id}: ${a.message}` }),
      ev.chart ? el("a", { href: `#${ev.chart}`, id: "evidence-link", text: "open the machine's charts at this time →" }) : ""),
    el("p", { class: "small muted", text: `opened ${fmtIso(a.opened_at, tz)}${a.acknowledged_at ? ` · acknowledged ${fmtIso(a.acknowledged_at, tz)} by ${a.acknowledged_by}` : ""}${a.resolved_at ? ` · resolved ${fmtIso(a.resolved_at, tz)} by ${a.resolved_by}` : ""}` }),
    el("div", { class: "grid two" }, el("table", { class: "compact" }, el("tbody", {}, facts)), chart));
    try {
      const t0 = ev.t_from, t1 = ev.t_to;
      if (!a.bearing || t0 === undefined) { emptyNote(chart, "No chart for this alert kind"); return; }
      const pad = Math.max(60, (t1 - t0) * 0.5);
      const q = { start: Math.max(0, t0 - pad), end: t1 + pad, max_points: 1000 };
      if (a.kind === "static_safety") {
        const s0 = await get(`/api/v1/dashboard/machines/${a.machine_id}/bearings/${encodeURIComponent(a.bearing)}/s0`, q);
        const layout = timeLayout(`s0 = C0/P0 ${a.bearing} (–)`, { tz });
        layout.shapes = [{ type: "line", xref: "paper", x0: 0, x1: 1, y0: a.threshold, y1: a.threshold, line: { color: "#D55E00", dash: "dash" } }];
        layout.annotations = [{ xref: "paper", x: 1, xanchor: "right", y: a.threshold, yanchor: "bottom", showarrow: false,
          text: `threshold s0 = ${fmt(a.threshold, 3)}`, font: { size: 11, color: "#8f3b00" } }];
        const g = breakGaps(s0.series.t, toPlotTimes(s0.series.t, tz), [s0.series.min]);
        plot(chart, [{ x: g.xs, y: g.cols[0], type: "scatter", mode: "lines", name: "s0", line: { color: PALETTE[3] } }], layout);
      } else {
        const h = await get(`/api/v1/machines/${a.machine_id}/bearings/${encodeURIComponent(a.bearing)}/history`, { ...q, quantity: "p" });
        plot(chart, envelope(h.series, toPlotTimes(h.series.t, tz), `P ${a.bearing}`, PALETTE[0]), timeLayout(`equivalent load P ${a.bearing} (N)`, { tz }));
      }
    } catch (e) { clear(chart).append(problemList(e)); }
  }

  const refilter = () => {
    st.status = statusSel.value; st.machine = mSel.value; st.kind = kSel.value;
    setQuery({ status: st.status === "active" ? null : st.status || "all", machine_id: st.machine, kind: st.kind });
    load();
  };
  if (query.status === "all") { st.status = ""; statusSel.value = ""; }
  [statusSel, mSel, kSel].forEach((s) => s.addEventListener("change", refilter));
  await load();
  ctx.every(5000, () => { if (parseHash().parts[0] === "alerts") load().catch(() => {}); });
}
