"""The dashboard in a real browser (Chromium via Playwright) against the real service."""

from __future__ import annotations

import re
from typing import Any
from urllib.parse import parse_qs, urlparse

import pytest
from tests.browser.conftest import ARTIFACTS, Server, Tab

pytestmark = pytest.mark.browser


def chart_x(page: Any, div: str) -> list[str]:
    """x values of the first data line (not a min–max band) in the plotly div, without the null
    rows that break a line at a data gap."""
    xs: list[str] = page.evaluate(
        f"() => {{ const d = document.getElementById('{div}');"
        " const t = (d.data || []).find(t => t.x && t.x.length && t.hoverinfo !== 'skip');"
        " return t ? t.x.filter(x => x !== null) : []; }")
    return xs


def test_login_fleet_machine_zoom(tab: Tab, server: Server) -> None:
    page = tab.page
    row = page.locator(f"#fleet-table tbody tr[data-id='{server.machine_id}']")
    assert "dmc850v-demo" in row.inner_text()
    assert row.get_attribute("data-status") in ("ok", "warning", "critical")
    tab.shot("fleet")
    # filter and sort without a reload
    page.fill("#fleet-filter", "no-such-machine")
    page.wait_for_selector("#fleet-body td.muted")
    assert page.locator("#fleet-body tr[data-id]").count() == 0
    page.fill("#fleet-filter", "dmc850")
    row.wait_for()
    page.click("#fleet-table th[data-key='residual_life_days']")
    assert page.get_attribute("#fleet-table th[data-key='residual_life_days']",
                              "aria-sort") == "ascending"
    assert "sort=residual_life_days" in page.url
    row.locator("a.machine-link").click()
    page.wait_for_function("() => document.getElementById('chart-forces')?.dataset.points > 0")
    page.wait_for_function("() => document.getElementById('chart-history')?.dataset.points > 0")
    n_hist = int(page.get_attribute("#chart-history", "data-points") or 0)
    assert n_hist > 0
    assert len(chart_x(page, "chart-history")) == n_hist
    # 20 s at 250 Hz = 5000 samples -> 2000 bins over the whole range
    spacing0 = float(page.get_attribute("#chart-forces", "data-spacing") or 0)
    assert page.locator("#schematic svg rect[data-bearing]").count() >= 8
    tab.shot("machine")
    # zoom: a narrow x range on the forces chart -> a request with start/end -> finer data
    xs = chart_x(page, "chart-forces")
    a, b = xs[len(xs) // 2], xs[len(xs) // 2 + 40]
    with page.expect_request(lambda r: "/forces?" in r.url and "start=" in r.url) as req:
        page.evaluate(f"() => Plotly.relayout('chart-forces', {{'xaxis.range': ['{a}', '{b}']}})")
    q = parse_qs(urlparse(req.value.url).query)
    assert float(q["end"][0]) - float(q["start"][0]) < 20.0
    assert q["max_points"] == ["2000"]
    page.wait_for_function(
        f"() => Number(document.getElementById('chart-forces').dataset.spacing) < {spacing0} * 0.9")
    spacing1 = float(page.get_attribute("#chart-forces", "data-spacing") or 0)
    # zoomed to ~40 bins of the full view: raw samples (1/250 s) instead of 2000 bins of 20 s
    assert spacing1 == pytest.approx(1 / 250.0, rel=0.05), (spacing0, spacing1)
    # the range is in the URL: a reload shows the same view
    assert re.search(r"from=\d+&to=\d+", page.url)
    page.reload()
    page.wait_for_function("() => document.getElementById('chart-forces')?.dataset.points > 0")
    assert page.input_value("#range-from") != ""
    tab.shot("machine-zoomed")


def test_screenshots_tablet(browser: Any, server: Server) -> None:
    from tests.browser.conftest import _track, login

    ctx = browser.new_context(viewport={"width": 820, "height": 1180}, base_url=server.base)
    page = ctx.new_page()
    t = _track(page)
    login(page, server.base)
    # every fleet column visible at tablet width, no sideways scrolling inside the table either
    over = page.evaluate("() => { const w = document.querySelector('#fleet-table').parentElement;"
                         " return w.scrollWidth - w.clientWidth; }")
    assert over <= 1, f"fleet table {over}px wider than its card at 820 px"
    t.shot("tablet-fleet")
    page.goto(f"{server.base}/#/machines/{server.machine_id}")
    page.wait_for_function("() => document.getElementById('chart-forces')?.dataset.points > 0")
    width = page.evaluate("() => document.documentElement.scrollWidth")
    assert width <= 830, f"page wider than the tablet viewport: {width}px"
    t.shot("tablet-machine")
    ctx.close()
    assert t.offsite == []
    assert (ARTIFACTS / "tablet-machine.png").exists()


def test_upload_trace_job_done_new_data(tab: Tab, server: Server) -> None:
    from tests.browser.conftest import simulated_csv

    page = tab.page
    page.goto(f"{server.base}/#/machines/{server.machine_id}")
    page.wait_for_function("() => document.getElementById('chart-forces')?.dataset.end > 0")
    end_before = float(page.get_attribute("#chart-forces", "data-end") or 0)
    f = simulated_csv(server.tmp / "upload.csv.gz", "test-workpiece", 3, duration_s=8.0)
    page.goto(f"{server.base}/#/upload?machine={server.machine_id}")
    page.wait_for_selector("#dropzone")
    page.set_input_files("#upload-input", str(f))
    item = page.locator(".file-item[data-name='upload.csv.gz']")
    item.wait_for()
    page.wait_for_selector(".file-item[data-name='upload.csv.gz'][data-state='done']",
                           timeout=90_000)
    assert "done" in item.locator(".file-status").inner_text()
    # both bars full: upload (XHR progress) and job
    assert item.locator(".progress").nth(0).get_attribute("aria-valuenow") == "100"
    assert item.locator(".progress").nth(1).get_attribute("aria-valuenow") == "100"
    trace_id = item.get_attribute("data-trace-id")
    tab.shot("upload")
    item.locator("a", has_text="open the machine").click()
    page.wait_for_function(
        f"() => document.getElementById('chart-forces')?.dataset.end > {end_before + 600}")
    assert page.locator(f"#traces-body a[href='#/traces/{trace_id}']").count() == 1
    # the new trace's page: module contributions and bearing loads
    page.click(f"#traces-body a[href='#/traces/{trace_id}']")
    page.wait_for_function("() => document.body.dataset.traceLoaded > 0")
    mods = page.get_attribute("#chart-modules", "data-modules") or ""
    assert "friction" in mods.split(","), mods
    assert int(page.get_attribute("#chart-torque", "data-points") or 0) > 100
    assert page.locator("#metrics-table tbody tr").count() >= 2  # the simulator gives a reference
    # zoom on the trace: 8 s at 250 Hz = 2000 samples -> [2, 3) s holds 250 raw samples
    with page.expect_request(lambda r: f"/dashboard/traces/{trace_id}?" in r.url
                             and "start=" in r.url) as req:
        page.evaluate("() => Plotly.relayout('chart-torque', {'xaxis.range': [2, 3]})")
    q = parse_qs(urlparse(req.value.url).query)
    assert float(q["start"][0]) == pytest.approx(2.0) and float(q["end"][0]) == pytest.approx(3.0)
    page.wait_for_function("() => document.getElementById('chart-torque').dataset.points == 250")
    assert "from=2.000&to=3.000" in page.url
    tab.shot("trace")


def test_upload_bad_columns_shows_problems(tab: Tab, server: Server) -> None:
    page = tab.page
    bad = server.tmp / "bad_columns.csv"
    bad.write_text("time_s,x_torque,x_pos_mm\n0.0,1.0,0.0\n0.004,1.1,0.01\n", encoding="utf-8")
    page.goto(f"{server.base}/#/upload?machine={server.machine_id}")
    page.wait_for_selector("#dropzone")
    page.set_input_files("#upload-input", str(bad))
    sel = ".file-item[data-name='bad_columns.csv'][data-state='rejected']"
    page.wait_for_selector(sel)
    text = page.locator(f"{sel} .file-problems").inner_text()
    assert "422" in page.locator(f"{sel} .file-status").inner_text()
    # the server's problems, next to the file: the missing v1 column and the unknown one
    assert "x_torque_nm" in text and "x_torque" in text, text
    assert "fix" in text
    # the file's size in bytes (52 B), not "5.20e-5 MB"
    assert "52 B" in page.locator(sel).inner_text()
    tab.shot("upload-rejected")


class Receiver:
    """A webhook receiver on 127.0.0.1 (a thread) that answers 204 and records what came."""

    def __init__(self) -> None:
        import json
        import threading
        from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

        got = self.got = []  # type: list[dict[str, Any]]

        class H(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                n = int(self.headers.get("content-length", "0"))
                body = json.loads(self.rfile.read(n) or b"{}")
                got.append({"headers": {k.lower(): v for k, v in self.headers.items()},
                            "body": body})
                self.send_response(204)
                self.end_headers()

            def log_message(self, *args: Any) -> None:
                return

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), H)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/hook"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def events(self) -> list[str]:
        return [str(g["body"].get("type") or g["body"].get("event")) for g in self.got]

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def test_alert_raised_acknowledged_webhook_logged(tab: Tab, server: Server) -> None:
    import time

    from tests.browser.conftest import simulated_bytes

    page = tab.page
    rx = Receiver()
    try:
        # an API key for a collector: the token is shown once, the list keeps only its prefix
        page.goto(f"{server.base}/#/settings?tab=keys")
        page.fill("#key-name", "collector hall 2")
        page.select_option("#key-role", "ingest")
        page.fill("#key-machines", str(server.machine_id))
        page.click("#key-create")
        token = page.locator("#new-key").inner_text()
        assert token.startswith("sw_")
        key_row = page.locator("#keys-table tbody tr", has_text="collector hall 2")
        assert token not in key_row.inner_text() and token[:10] in key_row.inner_text()
        tab.shot("settings-keys")
        # webhook endpoint through the settings page, then "send test"
        page.goto(f"{server.base}/#/settings?tab=webhooks")
        page.fill("#hook-url", rx.url)
        page.fill("#hook-desc", "browser test receiver")
        page.click("#hook-create")
        row = page.locator("#webhooks-table tbody tr", has_text=rx.url)
        row.wait_for()
        page.wait_for_selector("#hook-secret .secret code")  # the signing secret, shown once
        row.locator("button.send-test").click()
        page.wait_for_selector(
            "#deliveries-table tr[data-event='webhook.test'][data-status='delivered']")
        # a threshold rule that cutting loads break (s0 falls to ~6 in a cut, ~150 idle)
        page.goto(f"{server.base}/#/settings?tab=rules")
        page.fill("#rule-name", "s0 below 50 (test)")
        page.select_option("#rule-machine", str(server.machine_id))
        page.select_option("#rule-kind", "static_safety")
        page.fill("#rule-threshold", "50")
        page.click("#rule-create")
        page.locator("#rules-table tbody tr", has_text="s0 below 50 (test)").wait_for()
        tab.shot("settings-rules")
        # new results land -> the rule is evaluated -> alerts open; the open fleet page shows
        # it by itself (live polling, no reload)
        page.goto(f"{server.base}/#/fleet")
        fleet_row = f"#fleet-body tr[data-id='{server.machine_id}']"
        page.wait_for_selector(fleet_row)
        page.evaluate("() => { window.__sameDocument = true; }")
        with server.client() as c:
            r = c.post(f"/api/v1/machines/{server.machine_id}/traces",
                       content=simulated_bytes("test-workpiece", 4, duration_s=6.0),
                       params={"kind": "process", "torque_signal": "actual",
                               "position_side": "load"},
                       headers={"content-type": "application/vnd.apache.parquet"})
            assert r.status_code == 202, r.text
        server.wait_jobs(server.machine_id)
        page.wait_for_selector(f"{fleet_row}[data-status='critical']:not([data-alerts='0'])",
                               timeout=20_000)
        assert page.evaluate("() => window.__sameDocument === true")  # no reload happened
        tab.shot("fleet-alert")
        page.goto(f"{server.base}/#/alerts")
        first = page.locator("#alerts-body tr[data-status='open']").first
        first.wait_for(timeout=20_000)
        alert_id = first.get_attribute("data-id")
        assert "static safety" in first.inner_text()
        first.click()
        page.wait_for_selector("#alert-detail #chart-evidence .main-svg")
        detail = page.inner_text("#alert-detail")  # evidence with readable labels, not raw keys
        assert "radial load Fr" in detail and "fr_n" not in detail, detail
        tab.shot("alerts")
        first.locator("button.ack").click()
        page.wait_for_selector(f"#alerts-body tr[data-id='{alert_id}'][data-status='acknowledged']")
        # the delivery log shows the alert's events, delivered to the receiver
        page.goto(f"{server.base}/#/settings?tab=webhooks")
        t_end = time.monotonic() + 30
        while True:
            page.wait_for_selector("#deliveries-table")
            done = "[data-status='delivered']"
            opened = page.locator(f"#deliveries-table tr[data-event='alert.opened']{done}").count()
            acked = page.locator(f"#deliveries-table tr[data-event='alert.acknowledged']{done}"
                                 ).count()
            if opened >= 1 and acked == 1:
                break
            assert time.monotonic() < t_end, (opened, acked, rx.events())
            page.wait_for_timeout(500)
            page.click("#webhooks-table button.show-log")
        tab.shot("settings-webhooks")
        # at least once: a repeated webhook-id is a redelivery of the same message
        by_id: dict[str, list[Any]] = {}
        for g in rx.got:
            assert "webhook-signature" in g["headers"] and g["headers"].get("webhook-id")
            by_id.setdefault(g["headers"]["webhook-id"], []).append(g["body"])
        assert all(all(b == bs[0] for b in bs) for bs in by_id.values())
        kinds = {str(bs[0].get("type")) for bs in by_id.values()}
        assert {"alert.opened", "alert.acknowledged", "webhook.test"} <= kinds, kinds
    finally:
        rx.close()


def test_viewer_role_and_remaining_pages(browser: Any, server: Server) -> None:
    import json

    from tests.browser.conftest import VIEWER_PASSWORD, _track, login

    ctx = browser.new_context(viewport={"width": 1280, "height": 800}, base_url=server.base)
    page = ctx.new_page()
    t = _track(page)
    login(page, server.base, "viewer", VIEWER_PASSWORD)
    page.goto(f"{server.base}/#/alerts?status=all")
    page.wait_for_function("() => document.body.dataset.alertsLoaded !== undefined")
    assert page.locator("#alerts-body button.ack, #alerts-body button.resolve").count() == 0
    page.goto(f"{server.base}/#/settings?tab=keys")
    page.wait_for_selector("text=Only admins manage API keys.")
    page.goto(f"{server.base}/#/settings?tab=machines")
    page.wait_for_selector("#machines-table tbody tr")
    t.shot("settings-machines")
    # a diagnosis report in the report.json format of spindlewatch.diagnosis.report
    rep = {"format": "spindlewatch.diagnosis-report", "version": 1,
           "created_utc": "2026-12-13T00:00:00+00:00",
           "machine": "dmc850v-demo", "mode": "refit", "compare": {"x": "torque"}, "runtime_s": 4.2,
           "effects": [{"axis": "x", "name": "position_periodic_ripple", "step": 1,
                        "params": {"period_mm": 16.0, "amplitude_nm": 0.21},
                        "summary": {"period_mm": 16.0},
                        "evidence": {"bic_gain": 512.0}, "gap_before": 0.30, "gap_after": 0.11,
                        "gap_before_record": 0.31, "gap_after_record": 0.10}],
           "steps": [], "gap_history": {"x": [0.31, 0.10]}, "locate": {}, "force_metrics": {},
           "notes": [], "model_file": "model.json"}
    f = server.tmp / "report.json"
    f.write_text(json.dumps(rep), encoding="utf-8")
    page.goto(f"{server.base}/#/diagnosis")
    page.set_input_files("#diagnosis-input", str(f))
    card = page.locator(".effect[data-name='position_periodic_ripple']")
    card.wait_for()
    assert "0.3 → 0.11 N·m" in card.inner_text()
    assert "63.3 % smaller" in card.inner_text()  # 1 - 0.11/0.30
    page.wait_for_selector("#chart-gap-history .main-svg")
    t.shot("diagnosis")
    ctx.close()
    assert t.offsite == []


def test_maintenance_event_is_an_annotation(tab: Tab, server: Server) -> None:
    """A re-preload recorded in the middle of the seeded process trace shows on the machine's
    time charts as a labelled dashed line at that time (plant time zone: Europe/Berlin)."""
    page = tab.page
    with server.client() as c:
        tr = c.get(f"/api/v1/traces/{server.trace_ids[1]}").json()
        at = tr["t_start"] + tr["duration_s"] / 2
        r = c.post(f"/api/v1/machines/{server.machine_id}/maintenance",
                   json={"kind": "re_preloaded", "note": "browser test"})
        assert r.status_code == 201
        r = c.post(f"/api/v1/machines/{server.machine_id}/maintenance",
                   json={"kind": "re_preloaded", "at": at, "note": "browser test"})
        assert r.status_code == 201, r.text
    t0, t1 = int(tr["t_start"]), int(tr["t_start"] + tr["duration_s"]) + 1
    page.goto(f"{server.base}/#/machines/{server.machine_id}?from={t0}&to={t1}")
    page.wait_for_function("() => document.getElementById('chart-history')?.dataset.points > 0")
    ann = page.evaluate("() => (document.getElementById('chart-history').layout.annotations"
                        " || []).map(a => [a.x, a.text])")
    labels = [a for a in ann if "re preloaded" in a[1]]
    assert len(labels) == 1, ann  # the one inside the range, not the one recorded now
    from datetime import datetime
    from zoneinfo import ZoneInfo

    want = datetime.fromtimestamp(at, ZoneInfo("Europe/Berlin")).strftime("%Y-%m-%d %H:%M:%S")
    assert labels[0][0].startswith(want), (labels, want)
    tab.shot("machine-maintenance")


def test_numbers_for_planners_and_error_page(tab: Tab, server: Server) -> None:
    """Numbers a planner can read (no 1e-7 % damage, no 1e+6 h residual life), the air cut's
    metrics explained instead of a table of "0 %", a missing trace is an error, not empty cards,
    and the survival axis has round ticks (not synced to the damage axis)."""
    page = tab.page
    page.wait_for_selector(f"#fleet-table tbody tr[data-id='{server.machine_id}']")
    row = page.locator(f"#fleet-table tbody tr[data-id='{server.machine_id}']")
    cells = {k: row.locator("td").nth(i).inner_text() for i, k in
             enumerate(["status", "name", "worst", "damage", "hours", "days"])}
    with server.client() as c:
        m = next(x for x in c.get("/api/v1/dashboard/fleet").json()["machines"]
                 if x["id"] == server.machine_id)
    assert "e-" not in cells["damage"] and "e+" not in cells["hours"], cells
    if 0 < m["damage"] < 1e-5:  # < 0.001 % of the rated life
        assert cells["damage"] == "< 0.001 %", (cells, m["damage"])
    if m["residual_life_days"] is not None and m["residual_life_days"] > 50 * 365.25:
        assert cells["days"] == "> 50 years", (cells, m["residual_life_days"])
    # the seeded identification trace is an air cut: its reference never exceeds the active
    # threshold, so drive.metrics.score has no active samples and every deviation is null
    page.goto(f"{server.base}/#/traces/{server.trace_ids[0]}")
    page.wait_for_function("() => document.body.dataset.traceLoaded > 0")
    with server.client() as c:
        d = c.get(f"/api/v1/dashboard/traces/{server.trace_ids[0]}?max_points=10").json()
    if all(not m_ax["n_active"] for m_ax in d["metrics"].values()):
        assert page.locator("#metrics-none").count() == 1
        assert page.locator("#metrics-table").count() == 0
    page.goto(f"{server.base}/#/traces/2147483000")
    page.wait_for_selector("#page-error")
    assert "does not exist" in page.inner_text("#page-error")
    assert page.locator("#chart-torque").count() == 0
    page.goto(f"{server.base}/#/machines/{server.machine_id}")
    page.wait_for_function("() => document.getElementById('chart-damage')?._fullLayout?.yaxis2")
    ticks = page.evaluate("() => document.getElementById('chart-damage')._fullLayout.yaxis2"
                          "._vals.map(v => v.x)")
    assert ticks and all(abs(v - round(v)) < 1e-9 for v in ticks), ticks  # % at round values
    # hover: 4 significant digits with the unit of the axis, full names
    page.wait_for_function("() => document.getElementById('chart-forces')?.dataset.points > 0")
    hov = page.evaluate("() => document.getElementById('chart-forces').data"
                        ".filter(t => t.hoverinfo !== 'skip').map(t => t.hovertemplate)")
    assert hov and all(h == "%{y:.4~g} N" for h in hov), hov
    # a bearing row is chosen by keyboard as well as by a click
    page.focus("#bearing-table tbody tr[data-bearing='B2']")
    page.keyboard.press("Enter")
    page.wait_for_function("() => location.hash.includes('bearing=B2')")


def test_trace_page_shades_the_stalled_axis(tab: Tab, server: Server) -> None:
    """The seeded process trace cuts along X with Y standing (test workpiece step 1): on the Y
    tab the force chart shades exactly the API's stalled windows and says what they mean."""
    tid = server.trace_ids[1]
    with server.client() as c:
        d = c.get(f"/api/v1/dashboard/traces/{tid}?max_points=500").json()
    n_y = len(d["axes"]["y"]["stalled"])
    assert n_y > 0 and d["axes"]["x"]["stalled"] == []
    page = tab.page
    page.goto(f"{server.base}/#/traces/{tid}?axis=y")
    page.wait_for_function("() => document.body.dataset.traceLoaded > 0")
    page.get_by_role("tab", name="Y axis").click()
    page.wait_for_function(f"() => document.getElementById('chart-force').dataset.stalled == {n_y}")
    rects = page.evaluate("() => document.getElementById('chart-force').layout.shapes"
                          ".map(s => [s.x0, s.x1])")
    assert rects == d["axes"]["y"]["stalled"]
    assert "stands still while the other axis cuts" in page.inner_text("#stalled-note")
    page.get_by_role("tab", name="X axis").click()
    page.wait_for_function("() => document.getElementById('chart-force').dataset.stalled == 0")
    assert page.locator("#stalled-note").count() == 0
