"""The web page against a recorded API conversation (no backend): how it renders a saved
report.json, follows progress by server-sent events or by polling, and shows problem documents.

The page's static files are served from cellplan/service/static by Playwright's request routing;
the API answers come from sample_report.json and the shapes in cellplan/service/schemas.py. The
end-to-end test with the real server is test_page_e2e.py.
"""

from __future__ import annotations

import json
import re
import struct
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

STATIC = Path(__file__).resolve().parents[2] / "cellplan" / "service" / "static"

pytestmark = pytest.mark.browser

ORIGIN = "http://localhost:8765"
REPORT = json.loads((Path(__file__).parent / "sample_report.json").read_text())
JOB_ID = "j-0001"
CONTENT_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css"}


def png(width: int = 16, height: int = 8) -> bytes:
    """A small valid PNG (solid grey), standing in for a plot the job wrote."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    raw = b"".join(b"\x00" + b"\x80" * width for _ in range(height))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0,
            0, 0)) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def job(status: str, done: int | None = None, total: int | None = None,
        phase: str | None = None, **extra: Any) -> dict[str, Any]:
    files = [{"name": n, "url": f"/api/v1/jobs/{JOB_ID}/files/{n}", "bytes": 100}
             for n in ["R1.emi", "R2.emi", "report.json", *REPORT["plots"]]]
    return {"id": JOB_ID, "status": status, "cell": REPORT["cell"], "robots": ["R1", "R2"],
            "progress": {"phase": phase, "done": done, "total": total},
            "files": files if status == "succeeded" else [], **extra}


def sse(*states: dict[str, Any]) -> str:
    return "".join(f"event: status\ndata: {json.dumps(s)}\n\n" for s in states)


EXAMPLES = {"examples": [{
    "name": "two_robots", "title": "Two robots, two zones", "description": "Thesis cell.",
    "robots": ["R1", "R2"], "zones": ["A", "B"], "files": [],
    "jobs_url": "/api/v1/examples/two_robots/jobs"}]}
EMI = "[HEADER]\nGEAR_NOMINAL_VEL = 1.0\nCRC = 1\n[RECORDS]\n0 0 0 0 0 0 0\n[END]\n"

Handler = Callable[[Any], None]


def serve(page: Any, api: dict[tuple[str, str], Handler]) -> list[str]:
    """Route every request of the page: static files from disk, API calls to ``api``."""
    calls: list[str] = []

    def handle(route: Any) -> None:
        request = route.request
        path = re.sub(r"^https?://[^/]+", "", request.url).split("?")[0]
        if not path.startswith("/api/"):
            file = STATIC / ("index.html" if path == "/" else path.removeprefix("/static/"))
            if file.is_file():
                route.fulfill(body=file.read_bytes(),
                              content_type=CONTENT_TYPES.get(file.suffix, "text/plain"))
            else:
                route.fulfill(status=404, body="not found")
            return
        calls.append(f"{request.method} {path}")
        for (method, pattern), answer in api.items():
            if method == request.method and re.fullmatch(pattern, path):
                answer(route)
                return
        route.fulfill(status=404, content_type="application/problem+json",
                      body=json.dumps({"title": "Not found", "status": 404}))

    page.route("**/*", handle)
    return calls


def json_answer(body: Any, status: int = 200, media: str = "application/json") -> Handler:
    return lambda route: route.fulfill(status=status, content_type=media, body=json.dumps(body))


def result_api(events: Handler) -> dict[tuple[str, str], Handler]:
    files = f"/api/v1/jobs/{JOB_ID}/files/"
    return {
        ("GET", "/api/v1/examples"): json_answer(EXAMPLES),
        ("POST", "/api/v1/examples/two_robots/jobs"): json_answer(job("queued"), 202),
        ("GET", f"/api/v1/jobs/{JOB_ID}/events"): events,
        ("GET", f"/api/v1/jobs/{JOB_ID}/report"): json_answer(REPORT),
        ("GET", files + r".+\.png"): lambda r: r.fulfill(body=png(), content_type="image/png"),
        ("GET", files + r".+\.emi"): lambda r: r.fulfill(body=EMI, content_type="text/plain"),
    }


def check_result_view(page: Any) -> None:
    page.wait_for_selector("#result:not([hidden])")
    chosen = page.inner_text("#chosen-order")
    assert "R1 → R2" in chosen and "R2 → R1" in chosen
    rows = page.locator("#orders tbody tr")
    assert rows.count() == 4
    assert "chosen" in rows.nth(0).inner_text()
    assert "Solve_Succeeded" not in rows.nth(0).inner_text()
    assert "recorded order" in rows.nth(1).inner_text()
    assert "proven best" in page.inner_text("#search-summary")
    summary = page.inner_text("#result-summary")
    assert "cycle time 3.6 s, it could run in 2.412 s" in summary, summary  # the slack
    assert page.locator("#orders tr.chosen").count() == 1
    assert "deadlock" in rows.nth(3).inner_text()
    savings = page.locator("#savings tbody tr[data-robot=R1]").inner_text()
    # 100 * (1 - 1120877 / 3120455) = 64.1 %; predicted energy 2210 -> 1702 J is 23.0 %.
    assert "64.1 %" in savings and "23.0 %" in savings
    assert page.locator("#gantt rect.gantt-bar").count() == 8  # original and optimised
    page.wait_for_function(
        "[...document.querySelectorAll('#plots img')].every(i => i.complete && i.naturalWidth > 0)")
    assert page.locator("#plots img").count() == 3
    links = page.locator("#downloads a")
    names = [links.nth(i).get_attribute("download") for i in range(links.count())]
    assert names[0] == "R1.emi" and names.index("R1.emi") < names.index("R2.emi")
    # Every file of the job is offered, not only the EMI tables (the .src was zip-only).
    assert {f["name"] for f in job("succeeded")["files"]} <= set(names)


def test_result_from_events(page: Any, tmp_path: Path) -> None:
    stream = sse(job("queued"), job("running", 0, 4, "scoring orders"),
                 job("running", 3, 4, "scoring orders"), job("succeeded", 4, 4, "done"))
    serve(page, result_api(lambda r: r.fulfill(body=stream, content_type="text/event-stream")))
    page.goto(f"{ORIGIN}/")
    page.wait_for_selector("#example option[value=two_robots]", state="attached")
    page.click("#submit-button")
    check_result_view(page)
    assert page.get_attribute("#job-progress", "value") == "1"
    assert page.evaluate("location.hash") == f"#job={JOB_ID}"
    # Routed responses cannot become downloads in Playwright; the e2e test downloads for real.
    href = page.get_attribute("#downloads a[download='R1.emi']", "href")
    assert href == f"/api/v1/jobs/{JOB_ID}/files/R1.emi"
    assert "[RECORDS]" in page.evaluate("url => fetch(url).then(r => r.text())", href)
    page.screenshot(path=str(tmp_path / "result.png"), full_page=True)


def test_polling_when_events_fail(page: Any) -> None:
    states = iter([job("running", 1, 4, "scoring orders"), job("running", 2, 4, "scoring orders")])
    api = result_api(lambda r: r.fulfill(status=503, body="no streams"))

    def poll(route: Any) -> None:
        state = next(states, job("succeeded", 4, 4, "done"))
        route.fulfill(content_type="application/json", body=json.dumps(state))

    api[("GET", f"/api/v1/jobs/{JOB_ID}")] = poll
    calls = serve(page, api)
    page.goto(f"{ORIGIN}/")
    page.wait_for_selector("#example option[value=two_robots]", state="attached")
    page.click("#submit-button")
    check_result_view(page)
    assert calls.count(f"GET /api/v1/jobs/{JOB_ID}") >= 3


def test_problem_document_is_shown(page: Any) -> None:
    problem = {"type": "https://cellplan.dev/problems/invalid-input", "status": 422,
               "title": "The input is not valid", "detail": "cell.yaml:7: robots.0.source",
               "errors": [{"file": "cell.yaml", "line": 7, "field": "robots.0.source.emi",
                           "message": "no uploaded file named R9.emi",
                           "hint": "upload it with the cell"}]}
    serve(page, {("GET", "/api/v1/examples"): json_answer(EXAMPLES),
                 ("POST", "/api/v1/jobs"): json_answer(problem, 422, "application/problem+json")})
    page.goto(f"{ORIGIN}/")
    page.check("#source-upload")
    page.set_input_files("#cell-file", files=[
        {"name": "cell.yaml", "mimeType": "text/yaml", "buffer": b"name: x\n"}])
    page.click("#submit-button")
    page.wait_for_selector("#problem:not([hidden])")
    assert page.inner_text("#problem-title") == "The input is not valid"
    item = page.inner_text("#problem-list li")
    assert "cell.yaml:7" in item and "robots.0.source.emi" in item and "R9.emi" in item
    assert page.get_attribute("#problem", "role") == "alert"


def test_failed_job_shows_its_error(page: Any) -> None:
    error = {"title": "No order can be planned", "detail": "every order is infeasible",
             "errors": [{"message": "velocity limit 10 °/s", "field": "robots.0.joints.1"}]}
    stream = sse(job("running", 1, 2), job("failed", 2, 2, error=error))
    serve(page, result_api(lambda r: r.fulfill(body=stream, content_type="text/event-stream")))
    page.goto(f"{ORIGIN}/")
    page.wait_for_selector("#example option[value=two_robots]", state="attached")
    page.click("#submit-button")
    page.wait_for_selector("#problem:not([hidden])")
    assert page.inner_text("#problem-title") == "No order can be planned"
    assert "robots.0.joints.1" in page.inner_text("#problem-list")
    assert page.is_hidden("#result")


def test_controls_are_labelled(page: Any) -> None:
    """Every form control has a label; the progress bar is labelled and described."""
    stream = sse(job("running", 1, 4, "sequencing"), job("succeeded", 4, 4, "done"))
    serve(page, result_api(lambda r: r.fulfill(body=stream, content_type="text/event-stream")))
    page.goto(f"{ORIGIN}/")
    unlabelled = page.eval_on_selector_all(
        "input, select, progress",
        "nodes => nodes.filter(n => n.labels.length === 0).map(n => n.id || n.outerHTML)")
    assert unlabelled == []
    assert page.get_attribute("#job-progress", "aria-describedby") == "job-phase"
    assert page.get_attribute("#job-phase", "aria-live") == "polite"
    page.wait_for_selector("#example option[value=two_robots]", state="attached")
    page.click("#submit-button")
    page.wait_for_selector("#result:not([hidden])")
    assert page.locator("#savings thead th[scope=col]").count() >= 5
    assert page.locator("#gantt svg[role=img] title").count() >= 1
    assert page.eval_on_selector_all("#plots img", "imgs => imgs.every(i => i.alt.length > 0)")


# --- a first-time user (issue 14): screenshots go to CELLPLAN_SCREENSHOTS when it is set -------


def _shots(tmp_path: Path) -> Path:
    import os

    target = Path(os.environ.get("CELLPLAN_SCREENSHOTS") or tmp_path)
    target.mkdir(parents=True, exist_ok=True)
    return target


def shot(page: Any, tmp_path: Path, name: str) -> None:
    page.screenshot(path=str(_shots(tmp_path) / f"{name}.png"), full_page=True)


def test_the_default_example_is_the_simplest(page: Any, tmp_path: Path) -> None:
    many = {"examples": [
        {"name": "four", "title": "Four robots", "robots": ["R1", "R2", "R3", "R4"],
         "zones": ["Z1", "Z2", "Z3"], "files": []},
        {"name": "pair", "title": "Two robots", "robots": ["R1", "R2"], "zones": ["Z1"],
         "files": []},
        {"name": "one", "title": "One robot, one move", "robots": ["KR30"], "zones": [],
         "files": []},
        {"name": "real", "title": "Real", "robots": ["R30"], "zones": [], "files": ["x.emi"],
         "available": False}]}
    serve(page, {("GET", "/api/v1/examples"): json_answer(many)})
    page.goto(f"{ORIGIN}/")
    page.wait_for_selector("#example option[value=one]", state="attached")
    assert page.input_value("#example") == "one"
    shot(page, tmp_path, "first-visit")


def test_a_failed_job_says_why_once_in_an_error_style(page: Any, tmp_path: Path) -> None:
    message = "cycle_time_s 0.5 s is shorter than robot 'R1' needs"
    error = {"title": "The cell cannot be planned", "detail": f"cell.yaml:3: {message}",
             "errors": [{"file": "cell.yaml", "line": 3, "field": "cycle_time_s",
                         "message": message}]}
    stream = sse(job("running", 2, 2, "load"), job("failed", 2, 2, error=error))
    serve(page, result_api(lambda r: r.fulfill(body=stream, content_type="text/event-stream")))
    page.goto(f"{ORIGIN}/")
    page.wait_for_selector("#example option[value=two_robots]", state="attached")
    page.click("#submit-button")
    page.wait_for_selector("#problem:not([hidden])")
    assert page.inner_text("#problem").count(message) == 1  # the reason, once
    assert page.is_hidden("#job-progress")  # no full blue bar for a failure
    phase = page.locator("#job-phase")
    assert "failed" in phase.inner_text()
    assert phase.evaluate("e => getComputedStyle(e).color") == "rgb(179, 38, 30)"  # --bad
    shot(page, tmp_path, "failed-job")


def test_the_result_fits_800_px(page: Any, tmp_path: Path) -> None:
    page.set_viewport_size({"width": 800, "height": 900})
    stream = sse(job("succeeded", 4, 4, "done"))
    serve(page, result_api(lambda r: r.fulfill(body=stream, content_type="text/event-stream")))
    page.goto(f"{ORIGIN}/")
    page.wait_for_selector("#example option[value=two_robots]", state="attached")
    page.click("#submit-button")
    page.wait_for_selector("#result:not([hidden])")
    wide = page.evaluate("""() => [...document.querySelectorAll('#result .scroll')]
        .filter(d => d.scrollWidth > d.clientWidth + 1)
        .map(d => d.querySelector('table')?.id + ': ' + d.scrollWidth + ' > ' + d.clientWidth)""")
    assert wide == []  # no table scrolls sideways
    assert page.evaluate("document.documentElement.scrollWidth") <= 800
    shot(page, tmp_path, "result-800px")


def test_the_gantt_s_labels_never_overlap(page: Any, tmp_path: Path) -> None:
    """Crowded zone visits (short, touching bars of different zones): every bar label that is
    drawn lies inside its own bar, so no two labels overlap; the rest are named by the legend."""
    import copy

    report = copy.deepcopy(REPORT)
    crowded = [{"zone": z, "visit": i, "enter_time_s": 0.3 + 0.06 * i,
                "leave_time_s": 0.36 + 0.06 * i} for i, z in enumerate(["Z3", "Z2", "Z1"] * 3)]
    crowded.append({"zone": "Z10", "visit": 0, "enter_time_s": 1.2, "leave_time_s": 2.4})
    report["robots"]["R1"]["zone_visits"] = crowded
    api = result_api(lambda r: r.fulfill(body=sse(job("succeeded", 4, 4, "done")),
                                         content_type="text/event-stream"))
    api[("GET", f"/api/v1/jobs/{JOB_ID}/report")] = json_answer(report)
    serve(page, api)
    page.goto(f"{ORIGIN}/")
    page.wait_for_selector("#example option[value=two_robots]", state="attached")
    page.click("#submit-button")
    page.wait_for_selector("#gantt svg")
    boxes = page.evaluate("""() => [...document.querySelectorAll('#gantt .gantt-bar-label')]
        .map(t => { const b = t.getBoundingClientRect();
                    return [t.textContent, b.left, b.right, b.top, b.bottom]; })""")
    bars = page.evaluate("""() => [...document.querySelectorAll('#gantt rect.gantt-bar')]
        .map(r => { const b = r.getBoundingClientRect(); return [r.dataset.zone, b.left, b.right,
                    b.top, b.bottom]; })""")
    assert any(b[0] == "Z10" for b in boxes)  # a wide bar keeps its label
    for i, a in enumerate(boxes):
        assert any(z == a[0] and left <= a[1] + 0.5 and a[2] <= right + 0.5
                   for z, left, right, _, _ in bars), a  # inside a bar of its zone
        for b in boxes[i + 1:]:
            apart = a[2] <= b[1] or b[2] <= a[1] or a[4] <= b[3] or b[4] <= a[3]
            assert apart, (a, b)
    assert set(page.locator("#gantt .legend li").all_inner_texts()) >= {"Z1", "Z2", "Z3", "Z10"}
    page.locator("#gantt").screenshot(path=str(_shots(tmp_path) / "gantt-labels.png"))
