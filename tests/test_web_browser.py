"""End to end in a real headless browser (Debian's chromium through playwright): calibrate and
measure with rendered videos through the pages, then read the heights and the chart.

Skipped only when chromium is absent and this is not CI; in CI (CI=true) it must run."""

from __future__ import annotations

import os
import re

import pytest

from _web_helpers import Server, web_media  # noqa: F401  (web_media is a fixture)

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
# the README's screenshot is refreshed only on request: STATURE_SCREENSHOT=docs/screenshot-results.png
SCREENSHOT = os.environ.get("STATURE_SCREENSHOT")
IN_CI = os.environ.get("CI", "").lower() == "true"

if not os.path.exists(CHROMIUM) and not IN_CI:
    pytest.skip(f"{CHROMIUM} is not installed (bash scripts/setup.sh installs it as root); "
                "in CI this test runs", allow_module_level=True)

pytestmark = [pytest.mark.slow, pytest.mark.browser]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("web-browser")
    srv = Server(str(root / "data"), max_upload_mb=50, log_path=str(root / "serve.log")).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def test_calibrate_then_measure_in_the_browser(server, browser, web_media):
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    problems: list[str] = []
    page.on("pageerror", lambda err: problems.append(f"page error: {err}"))
    page.on("console", lambda msg: problems.append(f"console {msg.type}: {msg.text}") if msg.type == "error" else None)
    page.on("request", lambda req: None if req.url.startswith((server.url, "data:")) else
            problems.append(f"request outside the server: {req.url}"))
    marker = web_media["marker_truth"]["marker"]

    # Calibrate: the form, keyboard-style (labels find the fields), then the progress page.
    page.goto(server.url + "/calibrate")
    page.get_by_label("Marker video").set_input_files(web_media["marker"])
    page.get_by_label("Marker size (m)").fill(str(marker["size_m"]))
    page.get_by_label("Margin above the ground (m)").fill(str(marker["margin_m"]))
    page.get_by_label("ArUco dictionary").select_option(marker["dictionary"])
    page.get_by_label("Marker id (optional)").fill(str(marker["marker_id"]))
    page.get_by_role("button", name="Start calibration").click()
    page.wait_for_url(re.compile(r"/calibrations/[0-9a-f]{16}$"))
    page.wait_for_selector("#cf-chart", timeout=240_000)
    assert page.locator("#job-status").inner_text() == "done"
    assert page.evaluate("() => Chart.getChart(document.getElementById('cf-chart')).data.datasets.length") >= 2

    # Measure with it: motion detection on, the calibration's default method.
    page.get_by_role("link", name="Measure with this calibration").click()
    page.get_by_label("People video").set_input_files(web_media["people"])
    assert page.get_by_label("Motion detection").is_checked()
    page.get_by_role("button", name="Start measuring").click()
    page.wait_for_url(re.compile(r"/measurements/[0-9a-f]{16}$"))
    page.wait_for_selector("#people", timeout=300_000)
    assert page.locator("#job-status").inner_text() == "done"

    heights = page.locator(".person .height").all_inner_texts()
    assert heights, page.content()
    values = [float(re.match(r"([\d.]+) ± [\d.]+ m", h).group(1)) for h in heights]
    truths = web_media["people_heights"]
    for value in values:
        assert min(abs(value - t) for t in truths) < 0.10, (values, truths)
    chart = page.evaluate("""() => {
        const c = Chart.getChart(document.getElementById('height-chart'));
        return c.data.datasets.map(d => ({label: d.label, n: d.data.length}));
    }""")
    assert any(d["label"].startswith("person") and d["n"] > 3 for d in chart)
    assert any("average" in d["label"] for d in chart)
    assert page.locator(".frames img").count() >= 1
    assert page.evaluate("() => [...document.querySelectorAll('.frames img')].every(i => i.naturalWidth > 0)")

    shot = page.screenshot(path=SCREENSHOT, full_page=True)
    assert shot[:8] == b"\x89PNG\r\n\x1a\n"

    page.get_by_role("link", name="History").click()
    assert page.locator("#measurements tbody tr").count() == 1
    assert page.locator("#calibrations tbody tr").count() == 1
    assert problems == []
    page.close()


def test_refused_upload_shows_the_message_on_the_form(server, browser, tmp_path):
    fake = tmp_path / "holiday.mp4"
    fake.write_text("not a video, just text\n" * 20)
    page = browser.new_page(viewport={"width": 390, "height": 844})  # a phone
    page.goto(server.url + "/calibrate")
    page.get_by_label("Marker video").set_input_files(str(fake))
    page.get_by_label("Marker size (m)").fill("0.236")
    page.get_by_role("button", name="Start calibration").click()
    alert = page.get_by_role("alert")
    alert.wait_for()
    assert "not a video" in alert.inner_text()
    assert page.url.endswith("/calibrate")
    page.close()
