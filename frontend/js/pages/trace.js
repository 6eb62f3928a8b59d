// Trace page: measured torque vs the drive model, per axis the stacked torque of each correction
// module (their sum is the model torque), estimated vs reference force with the seed 000 metrics,
// and the bearing loads of this trace. Zoom refetches finer data (?from=&to= in s, in the URL).

import { get } from "../api.js";
import { AXIS_COLORS, PALETTE, emptyNote, ensurePlotly, envelope, onXRange, plot, secondsLayout } from "../charts.js";
import { clear, el, fmt, fmtTime, setQuery, toast, tzOf } from "../util.js";

const MAX_POINTS = 2000;
const MODULE_COLORS = { gravity: "#999999", friction: "#0072B2", inertia: "#E69F00", ripple: "#CC79A7",
  transfer: "#56B4E9", standstill: "#D55E00" };

const pctOrDash = (x) => (x === null || x === undefined ? "–" : `${fmt(100 * x, 3)} %`);

function metricsTable(m) {
  // an air cut (or a reference that never exceeds the active threshold) has no active samples:
  // every deviation is undefined (null), so say why instead of a table of "0 %"
  if (!m.n_active) {
    return el("p", { class: "muted small", id: "metrics-none",
      text: "No seed 000 metrics: the reference force never exceeds the active-sample threshold (max(20 N, 5 % of its 99th percentile)) — e.g. an air cut. The deviations are normalised to the reference's RMS during cutting, so they need cutting samples." });
  }
  const rows = [["raw", "raw"], ["filtered", "low-pass filtered"], ["direct_raw", "direct motor force, raw"], ["direct_filtered", "direct motor force, filtered"]];
  const body = rows.filter(([k]) => m[k]).map(([k, label]) => el("tr", {},
    el("td", { text: label }),
    el("td", { class: "num", text: pctOrDash(m[k].max_dev) }),
    el("td", { class: "num", text: pctOrDash(m[k].mean_dev) }),
    el("td", { class: "num", text: fmt(m[k].corr, 4) }),
    el("td", { class: "num", text: m[k].rms_ref_n === null ? "–" : `${fmt(m[k].rms_ref_n, 4)} N` })));
  return el("div", {}, el("table", { class: "compact", id: "metrics-table" },
    el("thead", {}, el("tr", {}, el("th", { text: "seed 000 eq. 2 (whole trace)" }), el("th", { class: "num", text: "max |ΔF| / RMS" }),
      el("th", { class: "num", text: "mean |ΔF| / RMS" }), el("th", { class: "num", text: "correlation" }), el("th", { class: "num", text: "RMS ref" }))),
    el("tbody", {}, body)),
  m.improvement_pct ? el("p", { class: "small", text: `mean deviation vs direct motor force: ${fmt(m.improvement_pct.raw, 3)} % better raw, ${fmt(m.improvement_pct.filtered, 3)} % filtered · ${m.n_active} active samples` }) : "");
}

export async function render(view, args, query, ctx) {
  await ensurePlotly();
  const id = Number(args[0]);
  const st = { from: query.from ? Number(query.from) : null, to: query.to ? Number(query.to) : null,
    axis: query.axis || null, bq: query.bq || "p", data: null, fetches: 0 };
  const head = el("div");
  const tabs = el("div", { class: "tabs", role: "tablist", id: "axis-tabs" });
  const cTorque = el("div", { class: "chart", id: "chart-torque" });
  const cStack = el("div", { class: "chart", id: "chart-modules" });
  const cForce = el("div", { class: "chart", id: "chart-force" });
  const metrics = el("div", { id: "metrics" });
  const bSel = el("select", { id: "trace-bq", "aria-label": "Bearing quantity" },
    ...[["p", "equivalent load P"], ["fr", "radial Fr"], ["fa", "axial Fa"]].map(([k, v]) => el("option", { value: k, text: v, selected: k === st.bq })));
  const cBear = el("div", { class: "chart", id: "chart-trace-bearings" });
  const note = el("p", { class: "muted", id: "trace-note" });
  view.append(head, note, tabs,
    el("div", { class: "grid two" },
      el("div", { class: "card" }, el("h2", { text: "Measured motor torque vs drive model" }), cTorque),
      el("div", { class: "card" }, el("h2", { text: "Drive-model torque by correction module (stacked)" }), cStack)),
    el("div", { class: "grid two" },
      el("div", { class: "card" }, el("h2", { text: "Estimated process force vs reference" }), cForce, metrics),
      el("div", { class: "card" }, el("div", { class: "row spread" }, el("h2", { text: "Bearing loads of this trace" }), bSel), cBear)));

  let tz = "UTC";
  async function load() {
    const token = ++st.fetches;
    const d = await get(`/api/v1/dashboard/traces/${id}`, { start: st.from ?? undefined, end: st.to ?? undefined, max_points: MAX_POINTS }, { signal: ctx.signal });
    if (token !== st.fetches) return;
    st.data = d;
    const axes = Object.keys(d.axes);
    if (!st.axis || !axes.includes(st.axis)) st.axis = axes[0];
    if (!head.childNodes.length) {
      const m = await get(`/api/v1/machines/${d.trace.machine_id}`);
      tz = tzOf(m);
      const t = d.trace;
      head.append(el("h1", {}, el("a", { href: "#/fleet", text: "Fleet" }), " › ", el("a", { href: `#/machines/${m.id}`, text: m.name }), ` › trace #${t.id}`),
        el("p", { class: "muted small", text: `${t.kind} · started ${fmtTime(t.t_start, tz)} (${tz}) · ${fmt(t.duration_s, 4)} s at ${fmt(t.fs_hz, 4)} Hz · ${t.n_samples} samples · tool ${t.tool_length_mm ?? "–"} mm · torque ${t.torque_signal}, positions ${t.position_side} side · drive model ${d.model_version ? `v${d.model_version}` : "none"}` }));
    }
    note.textContent = d.note || "";
    clear(tabs).append(...axes.map((a) => el("button", { type: "button", role: "tab", "aria-selected": String(a === st.axis), text: `${a.toUpperCase()} axis`,
      onclick: () => { st.axis = a; setQuery({ axis: a }); draw(); } })));
    draw();
  }

  function draw() {
    const d = st.data;
    const ax = d.axes[st.axis];
    const range = [d.start, d.end];
    const xs = (s) => s.t;
    // torque vs model
    const tt = envelope(ax.torque, xs(ax.torque), "measured torque", PALETTE[0]);
    if (ax.model_torque) tt.push(...envelope(ax.model_torque, xs(ax.model_torque), "drive model", PALETTE[1], { showBand: false }));
    if (ax.residual_torque) tt.push(...envelope(ax.residual_torque, xs(ax.residual_torque), "residual = process torque", PALETTE[2], { showBand: false }));
    plot(cTorque, tt, secondsLayout(`${st.axis.toUpperCase()} motor torque (N·m)`, { range }));
    cTorque.dataset.points = String(ax.torque.t.length);
    // stacked module contributions (mean per bin; top line = model torque)
    if (ax.components) {
      const names = Object.keys(ax.components);
      plot(cStack, names.map((n, i) => ({ x: ax.components[n].t, y: ax.components[n].mean, type: "scatter", mode: "lines",
        stackgroup: "modules", name: n, line: { width: 0.8, color: MODULE_COLORS[n] || PALETTE[i % PALETTE.length] } })),
      secondsLayout(`${st.axis.toUpperCase()} module torque (N·m)`, { range }));
      cStack.dataset.modules = names.join(",");
    } else emptyNote(cStack, "No drive model for this trace");
    // force vs reference
    const ft = [];
    if (ax.ref_force) ft.push(...envelope(ax.ref_force, xs(ax.ref_force), `reference F${st.axis}`, "#000000", { showBand: false }));
    if (ax.force) ft.push(...envelope(ax.force, xs(ax.force), `estimated F${st.axis}`, AXIS_COLORS[st.axis] || PALETTE[0]));
    if (ft.length) {
      const fl = secondsLayout(`force on the tool F${st.axis} (N)`, { range });
      // where the axis stands while the other XY axis cuts, static friction may carry part of
      // the load: the estimate is less trustworthy there (drive.stalled)
      const win = ax.stalled || [];
      fl.shapes = win.map(([a, b]) => ({ type: "rect", xref: "x", yref: "paper", x0: a, x1: b, y0: 0, y1: 1,
        fillcolor: "rgba(230,159,0,0.15)", line: { width: 0 }, layer: "below" }));
      if (win.length) fl.annotations = [{ x: win[0][0], y: 1, xref: "x", yref: "paper", yanchor: "bottom", xanchor: "left",
        text: "stalled axis", showarrow: false, font: { size: 11, color: "#8a5a00" } }];
      plot(cForce, ft, fl);
      cForce.dataset.stalled = String(win.length);
    } else emptyNote(cForce, "No force estimate");
    clear(metrics);
    if (ax.stalled && ax.stalled.length) {
      const secs = ax.stalled.reduce((acc, [a, b]) => acc + (b - a), 0);
      metrics.append(el("p", { class: "small", id: "stalled-note", text: `Shaded: ${st.axis.toUpperCase()} stands still while the other axis cuts (${ax.stalled.length} window${ax.stalled.length > 1 ? "s" : ""}, ${fmt(secs, 3)} s in view). Static friction may carry part of the load there, so the drive-based force can be low; the cross-reference model of seed 001 estimates it beside the chain.` }));
    }
    const m = d.metrics && d.metrics[st.axis];
    if (m) metrics.append(metricsTable(m));
    else metrics.append(el("p", { class: "muted small", text: ax.ref_force ? "" : "No reference force in this trace (metrics need fx_ref_n … columns)." }));
    // bearings
    const bt = Object.entries(d.bearings).map(([b, qs], i) => qs[st.bq] && ({ x: qs[st.bq].t, y: qs[st.bq].mean, type: "scatter", mode: "lines", name: b, line: { color: PALETTE[i % PALETTE.length], width: 1.2 } })).filter(Boolean);
    if (bt.length) plot(cBear, bt, secondsLayout(`${st.bq === "p" ? "P" : st.bq === "fr" ? "Fr" : "Fa"} per bearing (N)`, { range }));
    else emptyNote(cBear, "No bearing results (not processed yet or an identification trace)");
    document.body.dataset.traceLoaded = String(st.fetches);
  }

  bSel.addEventListener("change", () => { st.bq = bSel.value; setQuery({ bq: st.bq }); draw(); });
  await load();
  for (const c of [cTorque, cStack, cForce, cBear]) {
    onXRange(c, (a, b) => {
      st.from = a === null ? null : Math.max(0, Number(a)); st.to = b === null ? null : Number(b);
      setQuery({ from: st.from === null ? null : st.from.toFixed(3), to: st.to === null ? null : st.to.toFixed(3) });
      load().catch((e) => { if (e.name !== "AbortError") toast(e.message, true); });
    });
  }
}
