// Settings (role permitting): machines and their description, API keys (shown once), alert
// rules, webhooks with their delivery log and a "send test" button.

import { canMaintain, del, get, isAdmin, post, put } from "../api.js";
import { clear, el, fmt, fmtIso, fmtTime, problemList, setQuery, toast } from "../util.js";

const RULE_PARAM = {
  residual_life: ["hours", "residual life below (h)", 500],
  survival: ["probability", "survival probability below (0–1)", 0.95],
  static_safety: ["s0_min", "static safety s0 below (–)", 2],
  damage_rate: ["factor", "damage rate above × long-run median", 3],
  estimation_health: ["residual_n", "RMS force at standstill above (N)", 200],
  no_data: ["after_s", "no data for longer than (s)", 3600],
};

function section(title, ...body) { return el("div", { class: "card" }, el("h2", { text: title }), ...body); }

async function machinesTab(box) {
  const ms = await get("/api/v1/machines");
  const tbody = el("tbody");
  const editor = el("div");
  for (const m of ms) {
    tbody.append(el("tr", { class: "clickable", onclick: () => edit(m) }, el("td", { text: `#${m.id}` }), el("td", { text: m.name }),
      el("td", { text: m.model_version ? `v${m.model_version}` : "–" }), el("td", { text: (m.description && m.description.timezone) || "browser's" }),
      el("td", { text: `${m.description.sample_rate_hz ?? "?"} Hz, axes ${Object.keys(m.description.axes || {}).join("/")}` }),
      el("td", { text: fmtIso(m.updated_at, Intl.DateTimeFormat().resolvedOptions().timeZone) })));
  }
  function edit(m) {
    const name = el("input", { value: m ? m.name : "", id: "machine-name", "aria-label": "Machine name" });
    const desc = el("textarea", { rows: "18", id: "machine-description", "aria-label": "Description JSON" });
    desc.value = JSON.stringify(m ? m.description : (ms[0] ? ms[0].description : { sample_rate_hz: 250, axes: {} }), null, 2);
    const msg = el("div");
    const save = el("button", { class: "primary", type: "button", text: m ? "Save description" : "Create machine", disabled: !isAdmin(), onclick: async () => {
      clear(msg);
      let d;
      try { d = JSON.parse(desc.value); } catch (e) { msg.append(el("p", { class: "error", text: `The description is not valid JSON: ${e.message}` })); return; }
      try {
        const r = m ? await put(`/api/v1/machines/${m.id}`, { name: name.value, description: d }) : await post("/api/v1/machines", { name: name.value, description: d });
        toast(`Machine ${r.name} saved`); machinesTab(clear(box));
      } catch (e) { msg.append(problemList(e)); }
    } });
    clear(editor).append(el("h3", { text: m ? `Machine #${m.id}` : "New machine" }),
      el("div", { class: "filters" }, el("label", {}, "Name", name)), desc,
      el("p", { class: "muted small", text: "Axes, sample rate and the [spindle] section as JSON (the machine TOML). Add \"timezone\": \"Europe/Berlin\" to show the plant's local time." }),
      el("div", { class: "row" }, save, isAdmin() ? "" : el("span", { class: "muted small", text: "admins only" })), msg);
  }
  box.append(section("Machines", el("div", { class: "table-wrap" }, el("table", { id: "machines-table" }, el("thead", {}, el("tr", {},
    el("th", { text: "Id" }), el("th", { text: "Name" }), el("th", { text: "Model" }), el("th", { text: "Time zone" }), el("th", { text: "Description" }), el("th", { text: "Updated" }))), tbody)),
  el("div", { class: "row" }, el("button", { type: "button", text: "New machine…", disabled: !isAdmin(), onclick: () => edit(null) })), editor));
}

async function keysTab(box, newKey = null) {
  if (!isAdmin()) { box.append(section("API keys", el("p", { class: "muted", text: "Only admins manage API keys." }))); return; }
  const keys = await get("/api/v1/keys");
  const name = el("input", { id: "key-name", placeholder: "collector hall 2", "aria-label": "Key name" });
  const role = el("select", { id: "key-role", "aria-label": "Role" }, ...["ingest", "viewer", "maintainer", "admin"].map((r) => el("option", { value: r, text: r })));
  const scope = el("input", { id: "key-machines", placeholder: "e.g. 1,2 (empty: all)", "aria-label": "Machine ids" });
  const out = el("div");
  const tbody = el("tbody", {}, ...keys.map((k) => el("tr", {}, el("td", { text: k.name }), el("td", {}, el("code", { text: `${k.prefix}…` })),
    el("td", { text: k.role }), el("td", { text: k.machine_ids ? k.machine_ids.join(", ") : "all" }), el("td", { text: fmtIso(k.created_at, "UTC") }),
    el("td", { text: k.last_used_at ? fmtIso(k.last_used_at, "UTC") : "never" }),
    el("td", {}, k.revoked_at ? `revoked ${fmtIso(k.revoked_at, "UTC")}` : el("button", { type: "button", class: "danger", text: "Revoke", onclick: async () => {
      if (!confirm(`Revoke key ${k.name}?`)) return;
      try { await del(`/api/v1/keys/${k.id}`); toast("Key revoked"); keysTab(clear(box)); } catch (e) { toast(e.message, true); }
    } })))));
  box.append(section("API keys", el("div", { class: "table-wrap" }, el("table", { id: "keys-table" }, el("thead", {}, el("tr", {},
    el("th", { text: "Name" }), el("th", { text: "Prefix" }), el("th", { text: "Role" }), el("th", { text: "Machines" }), el("th", { text: "Created (UTC)" }), el("th", { text: "Last used" }), el("th", { text: "" }))), tbody)),
  el("h3", { text: "New key" }),
  el("div", { class: "filters" }, el("label", {}, "Name", name), el("label", {}, "Role", role), el("label", {}, "Machines", scope),
    el("button", { class: "primary", type: "button", id: "key-create", text: "Create key", onclick: async () => {
      clear(out);
      const ids = scope.value.trim() ? scope.value.split(",").map((x) => Number(x.trim())) : null;
      try {
        const k = await post("/api/v1/keys", { name: name.value, role: role.value, machine_ids: ids });
        await keysTab(clear(box), k.key);
      } catch (e) { out.append(problemList(e)); }
    } })), el("div", { id: "key-out" }, out, newKey === null ? "" : el("div", { class: "secret" }, el("b", { text: "Copy the key now — it is shown once: " }), el("code", { id: "new-key", text: newKey })))));
}

async function rulesTab(box) {
  const [rules, machines] = await Promise.all([
    get("/api/v1/alert-rules"),
    get("/api/v1/machines").catch(() => [])]);
  const mName = Object.fromEntries(machines.map((m) => [m.id, m.name]));
  const tbody = el("tbody", {}, ...rules.map((r) => {
    const [pk] = RULE_PARAM[r.kind] || [null];
    return el("tr", { dataset: { id: String(r.id) } }, el("td", { text: r.name }), el("td", { text: r.machine_id ? mName[r.machine_id] || `#${r.machine_id}` : "every machine" }),
      el("td", { text: r.kind.replace(/_/g, " ") }), el("td", { text: pk ? `${pk} = ${fmt(r.params[pk], 4)}` : JSON.stringify(r.params) }),
      el("td", { text: r.params.bearing || "all" }), el("td", { text: r.enabled ? "enabled" : "disabled" }),
      el("td", {}, canMaintain() ? el("button", { type: "button", text: r.enabled ? "Disable" : "Enable", onclick: async () => {
        try { await put(`/api/v1/alert-rules/${r.id}`, { name: r.name, machine_id: r.machine_id, kind: r.kind, enabled: !r.enabled, ...r.params }); rulesTab(clear(box)); } catch (e) { toast(e.message, true); }
      } }) : "", " ", canMaintain() ? el("button", { type: "button", class: "danger", text: "Delete", onclick: async () => {
        if (!confirm(`Delete rule ${r.name} and its alerts?`)) return;
        try { await del(`/api/v1/alert-rules/${r.id}`); rulesTab(clear(box)); } catch (e) { toast(e.message, true); }
      } }) : ""));
  }));
  const name = el("input", { id: "rule-name", placeholder: "s0 below 2", "aria-label": "Rule name" });
  const machine = el("select", { id: "rule-machine", "aria-label": "Machine" }, el("option", { value: "", text: "every machine" }), ...machines.map((m) => el("option", { value: String(m.id), text: m.name })));
  const kind = el("select", { id: "rule-kind", "aria-label": "Kind" }, ...Object.keys(RULE_PARAM).map((k) => el("option", { value: k, text: k.replace(/_/g, " ") })));
  const thrLabel = el("span");
  const thr = el("input", { id: "rule-threshold", type: "number", step: "any", "aria-label": "Threshold" });
  const bearing = el("input", { id: "rule-bearing", placeholder: "all bearings", size: "8", "aria-label": "Bearing" });
  const msg = el("div");
  const sync = () => { const [, label, def] = RULE_PARAM[kind.value]; thrLabel.textContent = label; thr.value = String(def); };
  kind.addEventListener("change", sync); sync();
  box.append(section("Alert rules", el("div", { class: "table-wrap" }, el("table", { id: "rules-table" }, el("thead", {}, el("tr", {},
    el("th", { text: "Name" }), el("th", { text: "Machine" }), el("th", { text: "Kind" }), el("th", { text: "Threshold" }), el("th", { text: "Bearing" }), el("th", { text: "State" }), el("th", { text: "" }))), tbody)),
  canMaintain() ? el("div", {}, el("h3", { text: "New rule" }), el("div", { class: "filters" }, el("label", {}, "Name", name), el("label", {}, "Machine", machine), el("label", {}, "Kind", kind),
    el("label", {}, thrLabel, thr), el("label", {}, "Bearing", bearing),
    el("button", { class: "primary", type: "button", id: "rule-create", text: "Create rule", onclick: async () => {
      clear(msg);
      const [pk] = RULE_PARAM[kind.value];
      try {
        const r = await post("/api/v1/alert-rules", { name: name.value, machine_id: machine.value ? Number(machine.value) : null, kind: kind.value, bearing: bearing.value || null, [pk]: Number(thr.value) });
        toast("Rule created"); rulesTab(clear(box));
      } catch (e) { msg.append(problemList(e)); }
    } })), msg) : el("p", { class: "muted", text: "Maintainers and admins configure rules." })));
}

async function webhooksTab(box, newSecret = null) {
  if (!isAdmin()) { box.append(section("Webhooks", el("p", { class: "muted", text: "Only admins manage webhooks." }))); return; }
  const [hooks, evs] = await Promise.all([
    get("/api/v1/webhooks"),
    get("/api/v1/webhook-events")]);
  const log = el("div", { id: "delivery-log" });
  async function showLog(h) {
    const ds = await get(`/api/v1/webhooks/${h.id}/deliveries`, { limit: 50 });
    clear(log).append(el("h3", { text: `Delivery log of ${h.url}` }), el("div", { class: "table-wrap" }, el("table", { id: "deliveries-table", class: "compact" },
      el("thead", {}, el("tr", {}, el("th", { text: "Event" }), el("th", { text: "webhook-id" }), el("th", { text: "Status" }), el("th", { class: "num", text: "Attempts" }),
        el("th", { text: "Last code" }), el("th", { text: "Attempt log (time, code, latency, error)" }), el("th", { text: "" }))),
      el("tbody", {}, ...ds.map((d) => el("tr", { dataset: { event: d.event, status: d.status } }, el("td", { text: d.event }), el("td", {}, el("code", { text: d.webhook_id })),
        el("td", { text: d.status }), el("td", { class: "num", text: String(d.attempts) }), el("td", { text: d.last_status_code ?? "–" }),
        el("td", { class: "small" }, ...d.log.map((a) => el("div", { text: `#${a.attempt} ${fmtTime(a.at, Intl.DateTimeFormat().resolvedOptions().timeZone)} → ${a.status_code ?? "no answer"} in ${fmt(a.latency_ms, 3)} ms${a.error ? ` (${a.error})` : ""}` }))),
        el("td", {}, el("button", { type: "button", text: "Redeliver", onclick: async () => {
          try { await post(`/api/v1/webhooks/${h.id}/deliveries/${d.id}/redeliver`); toast("Queued again"); showLog(h); } catch (e) { toast(e.message, true); }
        } }))))))),
    ds.length ? "" : el("p", { class: "muted", text: "No deliveries yet." }));
  }
  const tbody = el("tbody", {}, ...hooks.map((h) => el("tr", { dataset: { id: String(h.id) } }, el("td", {}, el("code", { text: h.url })), el("td", { text: h.events.join(", ") }),
    el("td", { text: h.enabled ? "enabled" : `disabled${h.disabled_reason ? `: ${h.disabled_reason}` : ""}` }),
    el("td", {}, el("button", { type: "button", class: "send-test", text: "Send test", onclick: async () => {
      try { const d = await post(`/api/v1/webhooks/${h.id}/test`); toast(`Test ${d.status} (HTTP ${d.last_status_code ?? "–"})`, d.status !== "delivered"); showLog(h); } catch (e) { toast(e.message, true); }
    } }), " ", el("button", { type: "button", class: "show-log", text: "Delivery log", onclick: () => showLog(h) }), " ",
    el("button", { type: "button", text: h.enabled ? "Disable" : "Enable", onclick: async () => {
      try { await put(`/api/v1/webhooks/${h.id}`, { enabled: !h.enabled }); webhooksTab(clear(box)); } catch (e) { toast(e.message, true); }
    } }), " ", el("button", { type: "button", class: "danger", text: "Delete", onclick: async () => {
      if (!confirm(`Delete webhook ${h.url}?`)) return;
      try { await del(`/api/v1/webhooks/${h.id}`); webhooksTab(clear(box)); } catch (e) { toast(e.message, true); }
    } })))));
  const url = el("input", { id: "hook-url", size: "40", placeholder: "https://cmms.example.com/hooks/spindlewatch", "aria-label": "Webhook URL" });
  const boxes = evs.events.map((e) => el("label", {}, el("input", { type: "checkbox", value: e, checked: true, class: "hook-event" }), ` ${e}`));
  const descr = el("input", { id: "hook-desc", placeholder: "description", "aria-label": "Description" });
  const msg = el("div");
  box.append(section("Webhooks", el("div", { class: "table-wrap" }, el("table", { id: "webhooks-table" }, el("thead", {}, el("tr", {},
    el("th", { text: "URL" }), el("th", { text: "Events" }), el("th", { text: "State" }), el("th", { text: "" }))), tbody)),
  el("h3", { text: "New endpoint" }), el("div", { class: "filters" }, el("label", {}, "URL", url), el("label", {}, "Description", descr), el("div", { class: "row" }, ...boxes),
    el("button", { class: "primary", type: "button", id: "hook-create", text: "Add endpoint", onclick: async () => {
      clear(msg);
      try {
        const h = await post("/api/v1/webhooks", { url: url.value, description: descr.value, events: boxes.map((b) => b.firstChild).filter((c) => c.checked).map((c) => c.value) });
        await webhooksTab(clear(box), h.secret || "");
      } catch (e) { msg.append(problemList(e)); }
    } })), msg, el("div", { id: "hook-secret" }, newSecret === null ? "" : el("div", { class: "secret" }, el("b", { text: "Signing secret (shown once): " }), el("code", { text: newSecret }))),
  el("p", { class: "muted small", text: `Payloads are signed per Standard Webhooks (webhook-id, webhook-timestamp, webhook-signature), schema version ${evs.schema_version}.` }), log));
  if (hooks.length) await showLog(hooks[0]);
}

const TABS = { machines: ["Machines", machinesTab], keys: ["API keys", keysTab], rules: ["Alert rules", rulesTab], webhooks: ["Webhooks", webhooksTab] };

export async function render(view, _args, query) {
  const tab = TABS[query.tab] ? query.tab : "machines";
  const box = el("div", { id: "settings-body" });
  const bar = el("div", { class: "tabs", role: "tablist" }, ...Object.entries(TABS).map(([k, [label]]) => el("button", {
    type: "button", role: "tab", id: `tab-${k}`, "aria-selected": String(k === tab), text: label,
    onclick: () => { setQuery({ tab: k }); bar.querySelectorAll("button").forEach((b) => b.setAttribute("aria-selected", String(b.id === `tab-${k}`))); load(k); } })));
  view.append(el("h1", { text: "Settings" }), bar, box);
  async function load(k) {
    clear(box);
    try { await TABS[k][1](box); } catch (e) { box.append(problemList(e)); }
  }
  await load(tab);
}
