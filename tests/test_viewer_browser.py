"""The 3-D viewer's pages in a real browser (headless Chromium with software WebGL).

Each kind of page (``rtsp --html``, ``view --html``, ``view --serve``, ``drm pick-place --html``)
is opened, the scene is waited for, and screenshots are checked: not blank, the robot's colour inside the robot's
projected bounding box (computed in the page from the three.js scene), and the robot moved
after the time slider was dragged.  The HTML pages load with the network disabled and every
request must stay on ``file://`` (``data:`` URLs are in-page).  Screenshots are kept under the
pytest tmp path (printed in every assertion message).  Skipped where no Chromium is installed
(``.ci/run`` installs Debian's ``chromium``).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ompl_tamp.cli import main
from ompl_tamp.viewer import ROBOT_NODE, ViewerOptions

pytestmark = pytest.mark.browser

CHROMIUM = os.environ.get("OMPL_TAMP_CHROMIUM") or next(
    (p for p in (shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")) if p), None
)
CHROMIUM_FLAGS = [
    "--headless=new",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    *(["--no-sandbox"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []),
]
VIEWPORT = {"width": 960, "height": 640}
ROBOT_RGB = np.array(ViewerOptions().robot_color) * 255

if CHROMIUM is None:
    pytest.skip("no Chromium installed (Debian: apt-get install chromium)", allow_module_level=True)
playwright_api = pytest.importorskip("playwright.sync_api", reason="playwright is a test extra")

# the robot's bounding box projected to CSS pixels of the canvas: [xmin, ymin, xmax, ymax]
_ROBOT_BOX_JS = f"""() => {{
  const THREE = MeshCat.THREE;
  const node = viewer.scene_tree.find(["meshcat", "{ROBOT_NODE}", "visuals"]).object;
  node.updateMatrixWorld(true);
  const box = new THREE.Box3().setFromObject(node);
  const cam = viewer.camera; cam.updateMatrixWorld(true);
  const el = viewer.renderer.domElement, r = el.getBoundingClientRect();
  let xs = [], ys = [];
  for (const x of [box.min.x, box.max.x])
    for (const y of [box.min.y, box.max.y])
      for (const z of [box.min.z, box.max.z]) {{
        const p = new THREE.Vector3(x, y, z).project(cam);
        xs.push(r.left + (p.x + 1) / 2 * r.width); ys.push(r.top + (1 - p.y) / 2 * r.height);
      }}
  return [Math.min(...xs), Math.min(...ys), Math.max(...xs), Math.max(...ys)];
}}"""

_SCENE_READY_JS = f"""() => typeof viewer !== 'undefined' && viewer.animator.duration > 0 &&
  viewer.scene_tree.find(["meshcat", "{ROBOT_NODE}", "visuals"]).object.children.length > 0"""


def _robot_mask(png: Path) -> np.ndarray:
    """Pixels of the robot's colour (any shading of it: same hue, darker or lighter)."""
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=np.float64)
    ref = ROBOT_RGB / np.linalg.norm(ROBOT_RGB)
    norm = np.linalg.norm(rgb, axis=2)
    cosine = (rgb @ ref) / np.maximum(norm, 1e-9)
    return (cosine > 0.985) & (norm > 60)


def _check_frame(png: Path, box: list[float], where: str) -> np.ndarray:
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB"))
    assert rgb.std() > 10 and len(np.unique(rgb.reshape(-1, 3), axis=0)) > 200, f"blank screenshot {png} ({where})"
    mask = _robot_mask(png)
    x0, y0, x1, y1 = (round(v) for v in box)
    h, w = mask.shape
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1 + 1), min(h, y1 + 1)
    assert x1 - x0 > 10 and y1 - y0 > 10, f"robot box {box} outside the view in {png} ({where})"
    inside = int(mask[y0:y1, x0:x1].sum())
    outside = int(mask.sum()) - inside
    assert inside > 300, f"only {inside} robot-coloured pixels inside the robot's box {box} in {png} ({where})"
    assert outside < 0.05 * inside, f"{outside} robot-coloured pixels outside its box in {png} ({where})"
    return mask


def _exercise(page: Any, url: str, shots: Path, kind: str) -> None:
    """Open ``url``, pause the playback, set the time slider to 10 % then 60 % of the motion,
    check both frames and that the robot moved between them."""
    page.goto(url)
    page.wait_for_function(_SCENE_READY_JS, timeout=90_000)
    page.click("text=Open Controls")
    page.locator("li.cr.function", has=page.locator("span.property-name", has_text=re.compile("^pause$"))).click()
    slider = page.locator("li.cr.number", has=page.locator("span.property-name", has_text=re.compile("^time$")))
    bar = slider.locator(".slider")
    size = bar.bounding_box()
    assert size is not None, f"no time slider on the {kind} page"
    masks = []
    for fraction in (0.1, 0.6):
        bar.click(position={"x": fraction * size["width"], "y": size["height"] / 2})
        page.wait_for_timeout(400)
        t, duration = page.evaluate("[viewer.animator.time, viewer.animator.duration]")
        assert abs(t - fraction * duration) < 0.1 * duration, f"the slider set t = {t} of {duration} s ({kind})"
        shot = shots / f"{kind}_{int(100 * fraction)}pct.png"
        page.screenshot(path=str(shot))
        masks.append(_check_frame(shot, page.evaluate(_ROBOT_BOX_JS), f"{kind}, t = {t:.2f} s"))
    moved = int((masks[0] ^ masks[1]).sum())
    assert moved > 0.2 * min(m.sum() for m in masks), f"the robot did not move ({moved} pixels); screenshots in {shots}"


@pytest.fixture(scope="module")
def plan_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A small RTSP plan (UR5 in the pipe cell) written as JSON and as ``rtsp --html`` (collision
    geometry: a small page); the JSON through ``view --html`` (the default visual meshes)."""
    out = tmp_path_factory.mktemp("viewer")
    plan, rtsp_html, view_html = out / "plan.json", out / "rtsp.html", out / "view.html"
    args = ["rtsp", "pipe", "--robot", "ur5", "--points", "4", "--time-limit", "1", "--seed", "3"]
    assert main([*args, "--json", str(plan), "--html", str(rtsp_html), "--geometry", "collision"]) in (0, 1)
    assert main(["view", str(plan), "--html", str(view_html), "--fps", "10"]) == 0
    shots = tmp_path_factory.mktemp("screenshots")
    print(f"viewer screenshots in {shots}")
    return {"json": plan, "rtsp": rtsp_html, "view": view_html, "shots": shots}


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """One headless Chromium (fresh profile) for all pages of the module."""
    with playwright_api.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp()),
            executable_path=CHROMIUM,
            args=CHROMIUM_FLAGS,
            headless=True,
            viewport=VIEWPORT,
        )
        yield context
        context.close()


@pytest.fixture(scope="module")
def pick_place_html(plan_files: dict[str, Path]) -> Path:
    """``ompl-tamp drm pick-place --html`` on a small roadmap (the box standing still: the arm
    goes pick -> place -> pick without re-planning)."""
    from robots.arm.pick_place import load_pick_place_scene
    from robots.arm.roadmap import RoadmapOptions, build_roadmap
    from robots.arm.roadmap_store import save_roadmap
    from robots.parallel import EngineOptions

    scene = load_pick_place_scene("ur5", seed=0, static=True)
    options = RoadmapOptions(
        nodes=80, voxel_size=0.12, neighbours=8, workspace_low=scene.workspace_low, workspace_high=scene.workspace_high
    )
    roadmap_file = plan_files["json"].parent / "roadmap.npz"
    save_roadmap(build_roadmap(scene.cell, options, EngineOptions(serial=True), robot="ur5"), roadmap_file)
    page = plan_files["json"].parent / "pick_place.html"
    args = ["drm", "pick-place", "--robot", "ur5", "--static", "--roadmap", str(roadmap_file), "--quiet"]
    run_json = plan_files["json"].parent / "pick_place.json"
    assert main([*args, "--json", str(run_json), "--html", str(page), "--geometry", "collision", "--fps", "10"]) == 0
    return page


@pytest.mark.parametrize("kind", ["rtsp", "view", "pick_place"])
def test_html_page_offline(kind: str, plan_files: dict[str, Path], browser: Any, request: Any) -> None:
    if kind == "pick_place":
        plan_files = {**plan_files, "pick_place": request.getfixturevalue("pick_place_html")}
    browser.set_offline(True)
    page = browser.new_page()
    try:
        requests: list[str] = []
        page.on("request", lambda r: requests.append(r.url))
        _exercise(page, plan_files[kind].as_uri(), plan_files["shots"], kind)
        away = [u for u in requests if not u.startswith(("file://", "data:"))]
        assert not away, f"the {kind} page requested {away[:3]} (screenshots in {plan_files['shots']})"
    finally:
        page.close()


def test_live_viewer(plan_files: dict[str, Path], browser: Any) -> None:
    root = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)}
    command = ["view", str(plan_files["json"]), "--serve", "--geometry", "collision", "--fps", "10"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ompl_tamp.cli", *command],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        url = None
        assert proc.stdout is not None
        for line in proc.stdout:
            found = re.search(r"viewer at (http://127\.0\.0\.1:\d+/static/)", line)
            if found:
                url = found.group(1)
                break
        assert url, f"ompl-tamp view --serve printed no viewer URL (exit {proc.poll()})"
        browser.set_offline(False)
        page = browser.new_page()
        requests: list[str] = []
        page.on("request", lambda r: requests.append(r.url))
        _exercise(page, url, plan_files["shots"], "serve")
        page.close()
        away = [u for u in requests if not re.match(r"(http|ws)://127\.0\.0\.1[:/]|data:", u)]
        assert not away, f"the live viewer requested {away[:3]}"
    finally:
        proc.send_signal(signal.SIGTERM)  # serve() stops its meshcat-server on the way out
        try:
            tail = proc.communicate(timeout=30)[0]
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            tail = ""
    assert proc.returncode == 0 and "viewer stopped" in tail, f"view --serve did not stop cleanly: {tail[-500:]}"
