"""Motion paths: built-in paths and keyframe files, with errors that name the file and field."""

import numpy as np
import pytest

from liquidlab.nodes.tracker.motion import MotionPathError, load_path

TOML = """
[[keyframe]]
t = 0.0
position_cm = [0.0, 0.0, 0.0]
euler_deg = [0.0, 0.0, 0.0]

[[keyframe]]
t = 2.0
position_cm = [10.0, -20.0, 4.0]
euler_deg = [90.0, 0.0, 0.0]
button = 1
"""


def test_toml_keyframes_interpolate_linearly_and_by_slerp(tmp_path):
    path = tmp_path / "path.toml"
    path.write_text(TOML)
    p = load_path(path)
    position, euler, button = p.at(0.5)
    np.testing.assert_allclose(position, [2.5, -5.0, 1.0])
    np.testing.assert_allclose(euler, [22.5, 0, 0], atol=1e-9)  # constant angular speed
    assert button == 0 and p.at(2.5)[2] == 0  # loops after the last keyframe
    np.testing.assert_allclose(p.at(1.999999)[0], [10, -20, 4], atol=1e-4)


def test_csv_keyframes(tmp_path):
    path = tmp_path / "path.csv"
    path.write_text("t,x,y,z,azimuth,elevation,roll,button\n0,1,2,3,0,0,0,0\n1,1,2,5,0,30,0,1\n")
    position, euler, _ = load_path(path).at(0.5)
    np.testing.assert_allclose(position, [1, 2, 4])
    np.testing.assert_allclose(euler, [0, 15, 0], atol=1e-9)


@pytest.mark.parametrize(
    "name, text, match",
    [
        ("a.toml", "[[keyframe]]\nt = 0.0\nposition_cm = [0, 0, 0]\n", "keyframe 0: missing key euler_deg"),
        ("b.toml", TOML.replace("t = 2.0", "t = 0.0"), "field t: must start at 0 and increase"),
        ("c.toml", TOML + "\n[extra]\n", r"unknown table\(s\) \['extra'\]"),
        ("d.toml", TOML.replace("button = 1", "colour = 1"), r"keyframe 1: unknown key\(s\) \['colour'\]"),
        ("e.csv", "t,x,y,z\n0,1,2,3\n", r"missing column\(s\) \['azimuth'"),
        ("f.csv", "t,x,y,z,azimuth,elevation,roll\n0,1,2,x,0,0,0\n", "line 2"),
        ("g.toml", "[[keyframe", "g.toml"),
        ("h.txt", "", "not a built-in path"),
    ],
)
def test_bad_files_are_reported_with_the_path_and_field(tmp_path, name, text, match):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(MotionPathError, match=match) as info:
        load_path(path)
    assert name in str(info.value)


def test_missing_file_is_reported(tmp_path):
    with pytest.raises(MotionPathError, match="nope.csv"):
        load_path(tmp_path / "nope.csv")


def test_sweep_covers_the_hard_euler_cases():
    p = load_path("sweep")
    euler = np.array([p.at(t)[1] for t in np.arange(0, 20, 0.01)])
    assert euler[:, 1].max() > 89 and euler[:, 1].min() < -89
    assert np.any(np.abs(np.diff(euler[:, 0])) > 300)  # azimuth wraps at +-180
    assert {p.at(t)[2] for t in (0.5, 2.0)} == {0, 1}
