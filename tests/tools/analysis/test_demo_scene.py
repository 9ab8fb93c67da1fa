"""`analyze` on the shipped demo recording: the scene from t = 0, all of it in view, faucets too.

Where things must be drawn is found with a pinhole projection of the camera the render used
(pyvista's eye, focus, up and vertical view angle), written here; what is there, by the pixels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from liquidlab.tools.analysis import scene3d
from liquidlab.tools.analysis.load import open_run

pytestmark = pytest.mark.timeout(180)

DEMO = Path(__file__).resolve().parents[3] / "recordings" / "demo.mcap"
SIZE = (320, 240)
TIMES = (0.0, 6.0, 12.5, 14.3, 20.0, 27.0)  # under the tap, full, pouring, tilted, dipped, lifted


def project(camera, points, size):
    """Pixels (N, 2) of world points through pyvista's camera (eye, focus, up)."""
    eye, focus, up = (np.asarray(v, float) for v in camera)
    f = (focus - eye) / np.linalg.norm(focus - eye)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    rel = np.asarray(points, float) - eye
    t = 1 / np.tan(np.radians(scene3d.VIEW_ANGLE_DEG) / 2)
    x = rel @ s * t / (size[0] / size[1]) / (rel @ f)
    y = rel @ u * t / (rel @ f)
    return np.stack([(x + 1) / 2 * size[0], (1 - y) / 2 * size[1]], 1)


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    import imageio.v3 as iio

    with open_run(DEMO) as run:
        shown = {}
        for t in TIMES:
            path = scene3d.render(run, t, out / f"scene_{t}.png", SIZE)
            bodies = scene3d.bodies(run, t)
            corners = np.concatenate(
                [b["glass"][0].vertices for b in bodies]
                + [np.array(box).reshape(3, 2).T for box in scene3d.faucet_bounds(run)]
            )
            shown[t] = (
                iio.imread(path)[..., :3].astype(int),
                bodies,
                scene3d.camera(corners, SIZE),
                scene3d.faucet_bounds(run),
                corners,
            )
    return shown


def test_the_demo_has_its_scene_and_state_at_t_0(renders):
    image, bodies, *_ = renders[0.0]
    assert {b["name"] for b in bodies} == {"tank", "cup"}
    tank = next(b for b in bodies if b["name"] == "tank")
    assert tank["liquid"] is not None and tank["volume"] == pytest.approx(5e-3, rel=1e-9)
    assert (np.abs(image - 255).max(-1) > 30).sum() > 0.05 * image.shape[0] * image.shape[1]  # not blank


@pytest.mark.parametrize("t", TIMES)
def test_the_whole_scene_is_in_view_with_its_faucets_and_liquid(renders, t):
    image, bodies, camera, faucets, corners = renders[t]
    xy = project(camera, corners, SIZE)
    assert (xy >= 0).all() and (xy[:, 0] <= SIZE[0]).all() and (xy[:, 1] <= SIZE[1]).all(), xy
    border = np.concatenate(
        [
            image[-2:].reshape(-1, 3),
            image[:, :2].reshape(-1, 3),
            image[:, -2:].reshape(-1, 3),
            image[:2, SIZE[0] // 2 :].reshape(-1, 3),
        ]
    )  # the top left holds the time
    assert (np.abs(border - 255).max(-1) < 10).all(), "something is cut off at the edge"
    for box in faucets:
        x, y = np.round(project(camera, [np.array(box).reshape(3, 2).mean(1)], SIZE)[0]).astype(int)
        grey = image[y, x]
        assert grey.max() - grey.min() < 25 and grey.max() < 200, (t, grey)  # the faucet, not the sky
    for b in bodies:
        if b["liquid"] is None or b["volume"] < 1e-5:
            continue
        centre = b["liquid"].vertices.mean(0)
        x, y = np.round(project(camera, [centre], SIZE)[0]).astype(int)
        got = image[y - 1 : y + 2, x - 1 : x + 2].reshape(-1, 3).mean(0) / 255
        want = np.asarray(b["colour"][:3])
        # the liquid's colour seen through the glass: its hue, not the white background
        assert np.abs(got - 1).max() > 0.1 and np.argmax(got) == np.argmax(want), (t, b["name"], got, want)
