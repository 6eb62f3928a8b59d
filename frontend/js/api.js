// API access: same-origin fetch with the session cookie, CSRF header on unsafe methods,
// problem+json errors turned into ApiError (status, detail, errors[{field, message, fix}]).

export class ApiError extends Error {
  constructor(status, body) {
    super((body && (body.detail || body.title)) || `HTTP ${status}`);
    this.status = status;
    this.body = body || {};
    this.errors = (body && body.errors) || [];
  }
}

export const session = { me: null, onUnauthorized: null };

export function csrfToken() {
  const m = document.cookie.match(/(?:^|;\s*)sw_csrf=([^;]+)/);
  return m ? decodeURIComponent(m[1]) : "";
}

function withQuery(path, query) {
  if (!query) return path;
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(query)) {
    if (v !== undefined && v !== null && v !== "") q.set(k, String(v));
  }
  const s = q.toString();
  return s ? `${path}${path.includes("?") ? "&" : "?"}${s}` : path;
}

export async function api(path, { method = "GET", query, json, body, headers = {}, signal } = {}) {
  const unsafe = method !== "GET" && method !== "HEAD";
  const h = { Accept: "application/json", ...headers };
  if (unsafe) h["X-CSRF-Token"] = csrfToken();
  let payload = body;
  if (json !== undefined) {
    h["Content-Type"] = "application/json";
    payload = JSON.stringify(json);
  }
  const r = await fetch(withQuery(path, query), { method, headers: h, body: payload,
    credentials: "same-origin", signal });
  if (r.status === 204) return null;
  const text = await r.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { data = { detail: text }; }
  if (!r.ok) {
    if (r.status === 401 && session.onUnauthorized && !/\/auth\/(login|me)$/.test(path.split("?")[0])) {
      session.onUnauthorized();
    }
    throw new ApiError(r.status, data);
  }
  return data;
}

export const get = (path, query, opts = {}) => api(path, { ...opts, query });
export const post = (path, json, query) => api(path, { method: "POST", json, query });
export const put = (path, json) => api(path, { method: "PUT", json });
export const del = (path) => api(path, { method: "DELETE" });

// Upload with progress events (fetch has no upload progress): XMLHttpRequest.
export function uploadFile(path, query, file, contentType, onProgress) {
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open("POST", withQuery(path, query));
    xhr.setRequestHeader("Content-Type", contentType);
    xhr.setRequestHeader("Accept", "application/json");
    xhr.setRequestHeader("X-CSRF-Token", csrfToken());
    xhr.upload.onprogress = (e) => { if (e.lengthComputable) onProgress(e.loaded / e.total); };
    xhr.onload = () => {
      let data = null;
      try { data = JSON.parse(xhr.responseText); } catch { data = { detail: xhr.responseText }; }
      if (xhr.status >= 200 && xhr.status < 300) { onProgress(1); resolve(data); }
      else reject(new ApiError(xhr.status, data));
    };
    xhr.onerror = () => reject(new ApiError(0, { detail: "network error: is the server running?" }));
    xhr.send(file);
  });
}

export function canMaintain() {
  return session.me && ["maintainer", "admin"].includes(session.me.role);
}
export function isAdmin() {
  return session.me && session.me.role === "admin";
}
