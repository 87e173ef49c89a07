"""The report in a real browser (headless Chromium): loads cleanly, pictures decode, controls work."""

import numpy as np
import pytest


def _load(browser, path):
    browser.get(path.as_uri())
    browser.get_log("browser")  # drop what an earlier page logged
    browser.get(path.as_uri())
    assert browser.execute_script("return document.body.dataset.ready") == "1"


def _canvas(browser, fig_id):
    """The RGBA pixels (H, W, 4) a figure's canvas shows."""
    w, h, data = browser.execute_script(
        "const c = document.getElementById(arguments[0]).querySelector('canvas.pic');"
        "const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;"
        "return [c.width, c.height, Array.from(d)];", fig_id)
    return np.asarray(data, dtype=np.uint8).reshape(h, w, 4)


def _set(browser, el, value, event="input"):
    browser.execute_script(
        "arguments[0].value = arguments[1]; arguments[0].dispatchEvent(new Event(arguments[2]));", el, value, event)


def _png(data: bytes) -> np.ndarray:
    import cv2
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)


def _probe_fig(browser):
    return browser.execute_script(
        "return Array.from(document.querySelectorAll('figure.hdr')).find("
        "f => f.querySelector('.title').textContent.startsWith('HDR probe')).id")


@pytest.fixture
def page(browser, demo_run):
    _load(browser, demo_run / "report.html")
    return browser


def test_loads_without_console_errors(page):
    logs = page.get_log("browser")
    assert [e for e in logs if e["level"] in ("SEVERE", "WARNING")] == []


def test_every_image_decodes(page):
    imgs = page.execute_script(
        "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth, i.naturalHeight]);")
    assert len(imgs) >= 10
    bad = [i for i in imgs if not (i[1] and i[2] > 0 and i[3] > 0)]
    assert bad == []


def test_every_hdr_canvas_is_drawn(page):
    ids = page.execute_script("return Array.from(document.querySelectorAll('figure.hdr')).map(f => f.id);")
    assert len(ids) >= 8
    for fid in ids:
        px = _canvas(page, fid)
        assert px[..., 3].min() == 255 and px[..., :3].std() > 1.0, fid


def test_exposure_control_changes_the_shown_pixels(page, demo_run):
    fid = _probe_fig(page)
    ev_input = page.find_element("css selector", f"#{fid} input.ev")
    ev0 = float(ev_input.get_attribute("value"))
    before = _canvas(page, fid)[..., :3].astype(float)
    _set(page, ev_input, ev0 + 2)
    after = _canvas(page, fid)[..., :3].astype(float)
    assert after.mean() > before.mean() + 10
    assert page.find_element("css selector", f"#{fid} output.evout").text == f"{ev0 + 2:+.2f} EV"
    # the page's tone mapping against an independent sRGB encoding of the probe's pixels
    from iblkit.io import read_image
    probe = read_image(demo_run / "probe.exr").astype(np.float64) * 2.0 ** (ev0 + 2)
    x = np.clip(probe, 0, 1)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055) * 255
    assert after.shape == srgb.shape
    assert np.abs(after - srgb).max() <= 1.01


def test_false_colour_view_and_scale(page):
    fid = _probe_fig(page)
    tone = _canvas(page, fid)
    scale = page.find_element("css selector", f"#{fid} .scale")
    assert not scale.is_displayed()
    _set(page, page.find_element("css selector", f"#{fid} select.view"), "false", "change")
    fc = _canvas(page, fid)
    assert scale.is_displayed() and len(scale.find_elements("css selector", ".ticks span")) == 5
    assert np.abs(fc.astype(int) - tone.astype(int)).mean() > 10
    # viridis: the darkest sky pixel and the sun differ in hue, not only brightness
    assert len(np.unique(fc[..., :3].reshape(-1, 3), axis=0)) > 50


def test_before_after_slider_moves(page):
    fig = page.find_element("css selector", "figure.ba")
    slider = fig.find_element("css selector", "input.ba-slider")
    after = fig.find_element("css selector", "img.after")
    stack = fig.find_element("css selector", ".ba-stack")
    page.execute_script("arguments[0].scrollIntoView()", fig)
    _set(page, slider, 5)
    assert "95%" in page.execute_script("return getComputedStyle(arguments[0]).clipPath", after)
    left = _png(stack.screenshot_as_png).astype(float)
    _set(page, slider, 95)
    assert "5%" in page.execute_script("return getComputedStyle(arguments[0]).clipPath", after)
    line = fig.find_element("css selector", ".ba-line").value_of_css_property("left")
    right = _png(stack.screenshot_as_png).astype(float)
    assert left.shape == right.shape
    assert np.abs(left - right).mean() > 0.5  # the objects and their shadows appear
    assert float(line.rstrip("px")) > 0.9 * stack.size["width"]


def test_screenshot_is_not_blank(page):
    shot = _png(page.get_screenshot_as_png())
    assert shot is not None and shot.shape[0] > 500
    assert shot.std() > 20
    assert len(np.unique(shot.reshape(-1, 3) // 16, axis=0)) > 30




def test_positional_page_and_probe_picker(browser, positional_run):
    """One load of the ILF + Fiat Lux page: clean console, pictures decode, canvases drawn, and the
    probe picker (select and click) shows the picked probe's own pixels and numbers."""
    _load(browser, positional_run / "report.html")
    assert [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")] == []
    imgs = browser.execute_script(
        "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth, i.naturalHeight]);")
    assert len(imgs) >= 2 and all(i[1] and i[2] > 0 and i[3] > 0 for i in imgs), imgs
    for fid in browser.execute_script("return Array.from(document.querySelectorAll('figure.hdr')).map(f => f.id);"):
        assert _canvas(browser, fid)[..., 3].min() == 255, fid
    mos = browser.execute_script("return document.querySelector('figure.ilf-mosaic').id")
    pick = browser.find_element("css selector", "figure.ilf-pick")
    big = lambda: np.asarray(browser.execute_script(  # noqa: E731
        "const c = document.querySelector('figure.ilf-pick canvas.probe');"
        "return Array.from(c.getContext('2d').getImageData(0, 0, c.width, c.height).data);"),
        np.uint8).reshape(256, 256, 4)
    numbers = lambda: pick.find_element("css selector", "td[data-k='position (m)']").text  # noqa: E731
    mosaic = _canvas(browser, mos)
    assert pick.get_attribute("data-shown") == str(1 * 4 + 2)         # the middle probe (2, 1)
    for k, (i, j) in ((0, (0, 0)), (11, (3, 2))):
        _set(browser, pick.find_element("css selector", "select.probe"), str(k), "change")
        assert pick.get_attribute("data-shown") == str(k)
        shown = big()[..., :3].astype(int)
        tile = mosaic[j * 16:(j + 1) * 16, i * 16:(i + 1) * 16, :3].astype(int)
        assert np.abs(shown[::16, ::16] - tile).max() <= 1          # the probe's own pixels, 16× enlarged
        assert np.allclose([float(v) for v in numbers().strip("()").split(",")],
                           [0.1 + (i - 1.5) * 0.05, 0.0, -0.2 + (j - 1.0) * 0.04], atol=1e-4)
    assert browser.execute_script(
        "return document.querySelector('figure.ilf-mosaic rect.sel').getAttribute('x')") == str(3 * 16)
    # a click on tile (1, 2) of the mosaic picks that probe
    canvas = browser.find_element("css selector", f"#{mos} canvas.pic")
    browser.execute_script("arguments[0].scrollIntoView()", canvas)
    from selenium.webdriver.common.action_chains import ActionChains
    w, h = canvas.size["width"], canvas.size["height"]
    ActionChains(browser).move_to_element_with_offset(canvas, int((1.5 / 4 - 0.5) * w),
                                                      int((2.5 / 3 - 0.5) * h)).click().perform()
    assert pick.get_attribute("data-shown") == str(2 * 4 + 1)
    # re-exposing the mosaic re-draws the picked probe at the new exposure
    before = big()[..., :3].astype(float).mean()
    ev = browser.find_element("css selector", f"#{mos} input.ev")
    _set(browser, ev, float(ev.get_attribute("value")) - 2)
    assert big()[..., :3].astype(float).mean() < before - 10
