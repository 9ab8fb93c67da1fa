"""Keyframe interpolation against hand-computed poses; script checks; the demo against the scene."""

from __future__ import annotations

import math

import numpy as np
import pytest

from liquidlab.nodes.script.keyframes import ScriptError, load_script, load_scripts, scripts_from_dict
from liquidlab.nodes.script.node import DEMO
from liquidlab.nodes.world.geometry import capacity, cavity
from liquidlab.nodes.world.rotation import quat_to_matrix
from liquidlab.nodes.world.scene import load_scene

LAB = "launch/scenes/lab.toml"


def frames(*rows, **top):
    """A script dict from (time, position, tilt_deg) rows."""
    return {**top, "keyframe": [{"time": t, "position": list(p), "tilt_deg": list(a)} for t, p, a in rows]}


def one(data, source="<script>"):
    """The one path of a script of one target."""
    (script,) = scripts_from_dict(data, source)
    return script


def quat_z(deg):
    """Rotation by `deg` about world z, [w, x, y, z]."""
    h = math.radians(deg) / 2
    return np.array([math.cos(h), 0.0, 0.0, math.sin(h)])


def test_linear_positions_and_slerped_orientation():
    s = one(frames((1.0, (0, 0, 0), (0, 0, 0)), (3.0, (0.2, 0.4, -0.2), (0, 90, 0)), interpolation="linear"))
    position, orientation = s.at(1.5)  # a quarter of the way
    np.testing.assert_allclose(position, [0.05, 0.1, -0.05], atol=1e-12)
    np.testing.assert_allclose(orientation, quat_z(22.5), atol=1e-12)
    np.testing.assert_allclose(s.at(0.0)[0], [0, 0, 0])  # before the first keyframe: held
    np.testing.assert_allclose(s.at(9.0)[0], [0.2, 0.4, -0.2])  # after the last: held
    np.testing.assert_allclose(s.at(9.0)[1], quat_z(90), atol=1e-12)


def test_smoothstep_eases_and_loop_wraps():
    s = one(frames((0.0, (0, 0, 0), (0, 0, 0)), (2.0, (1, 0, 0), (0, 40, 0))))
    position, orientation = s.at(0.5)  # s = 0.25 eases to 3*0.25^2 - 2*0.25^3 = 0.15625
    np.testing.assert_allclose(position, [0.15625, 0, 0], atol=1e-12)
    np.testing.assert_allclose(orientation, quat_z(40 * 0.15625), atol=1e-12)
    np.testing.assert_allclose(s.at(2.5, loop=True)[0], [0.15625, 0, 0], atol=1e-12)
    np.testing.assert_allclose(s.at(2.5, loop=False)[0], [1, 0, 0])


def test_tilt_follows_the_seed_convention():
    # R = Rz(theta) Rx(phi) Ry(psi): phi = 90 deg alone turns the body axis +y to world +z.
    s = one(frames((0.0, (0, 0, 0), (90, 0, 0))))
    np.testing.assert_allclose(quat_to_matrix(s.at(0.0)[1]) @ [0, 1, 0], [0, 0, 1], atol=1e-12)


@pytest.mark.parametrize(
    "data, field, reason",
    [
        ({"keyframe": [{"time": 0, "position": [0, 0, 0], "speed": 1}]}, "keyframe[0].speed", "unknown key"),
        ({"colour": 1, "keyframe": [{"time": 0, "position": [0, 0, 0]}]}, "colour", "unknown key"),
        (frames((0.0, (0, 0, 0), (0, 0, 0)), (0.0, (1, 0, 0), (0, 0, 0))), "keyframe[1].time", "increase strictly"),
        (frames((2.0, (0, 0, 0), (0, 0, 0)), (1.0, (1, 0, 0), (0, 0, 0))), "keyframe[1].time", "increase strictly"),
        ({"keyframe": [{"time": "0", "position": [0, 0, 0]}]}, "keyframe[0].time", "expected a number"),
        ({"keyframe": [{"time": True, "position": [0, 0, 0]}]}, "keyframe[0].time", "expected a number"),
        ({"keyframe": [{"time": 0, "position": [0, 0]}]}, "keyframe[0].position", "3 numbers"),
        ({"keyframe": [{"time": 0, "position": [0, "a", 0]}]}, "keyframe[0].position[1]", "expected a number"),
        ({"keyframe": [{"time": 0, "position": [0, float("nan"), 0]}]}, "keyframe[0].position[1]", "not finite"),
        ({"keyframe": [{"time": 0}]}, "keyframe[0].position", "missing"),
        ({"keyframe": []}, "keyframe", "one or more"),
        ({"interpolation": "cubic", "keyframe": [{"time": 0, "position": [0, 0, 0]}]}, "interpolation", "not one of"),
        ({"target": 3, "keyframe": [{"time": 0, "position": [0, 0, 0]}]}, "target", "container name"),
    ],
)
def test_bad_scripts_name_the_field_and_the_reason(data, field, reason):
    with pytest.raises(ScriptError) as info:
        one(data, "bad.toml")
    assert info.value.field == field and reason in info.value.reason
    assert str(info.value).startswith(f"bad.toml: {field}: ")


def test_bad_files_name_the_file(tmp_path):
    with pytest.raises(ScriptError, match=r"missing\.toml: <file>: cannot read"):
        load_script(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[[keyframe]\ntime = 0\n")
    with pytest.raises(ScriptError, match=r"broken\.toml: <toml>: not valid TOML"):
        load_script(broken)


def test_the_demo_fills_pours_and_scoops_in_the_lab_scene():
    """The demo's numbers against the scene file: mouth under the tap long enough to fill,
    poured over the tank, dipped below the tank's level without touching its walls."""
    demo, scene = load_script(DEMO), load_scene(LAB)
    cup = next(c for c in scene.containers if c.name == demo.target)
    tank = next(c for c in scene.containers if c.name == "tank")
    tap = scene.faucets[0]
    assert cup.role == "held" and 20.0 <= demo.duration <= 30.0
    np.testing.assert_allclose(demo.at(0.0)[0], cup.base)  # starts where the scene puts the cup
    t = np.arange(0.0, demo.duration, 0.01)
    poses = [demo.at(x) for x in t]
    axis = np.array([quat_to_matrix(q) @ [0, 1, 0] for _, q in poses])
    mouth = np.array([p for p, _ in poses]) + cup.height * axis
    under_tap = (
        (np.hypot(mouth[:, 0] - tap.position[0], mouth[:, 2] - tap.position[2]) < cup.top_radius - 0.01)
        & (axis[:, 1] > 0.999)
        & (mouth[:, 1] < tap.position[1])
    )
    fill_s = capacity(cavity(cup)) * 1e6 / tap.rate_ml_per_s
    assert under_tap.sum() * 0.01 > 1.8 * fill_s  # fills even if the simulation runs at half speed
    tilted = axis[:, 1] < 0  # mouth down: pouring; it must be over the tank
    assert tilted.any() and np.all(np.hypot(mouth[tilted, 0], mouth[tilted, 2]) < 0.8 * tank.radius)
    poured = tank.volume_ml * 1e-6 + capacity(cavity(cup))  # the tank after the cup is poured in
    level_y = tank.base[1] + poured / (2 * math.sqrt(2) * tank.radius**2)
    dipped = mouth[:, 1] < level_y - 0.01
    assert dipped.sum() * 0.01 > 1.0
    inradius = tank.radius * math.cos(math.pi / tank.sides)
    base = np.array([p for p, _ in poses])
    assert np.all(np.hypot(base[dipped, 0], base[dipped, 2]) + cup.top_radius + cup.thickness < inradius)
    assert np.all(base[:, 1] - cup.thickness > tank.base[1] + 0.003)  # clear of the tank's floor
    np.testing.assert_allclose(axis[-1], [0, 1, 0], atol=1e-12)  # ends upright, lifted out
    assert mouth[-1][1] - cup.height > tank.base[1] + tank.height


def test_each_target_has_its_own_path_in_the_order_it_first_appears(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(
        'target = "cup"\ninterpolation = "linear"\n'
        "[[keyframe]]\ntime = 0.0\nposition = [0, 0, 0]\n"
        '[[keyframe]]\ntime = 0.0\nposition = [1, 0, 0]\ntarget = "tube"\n'
        "[[keyframe]]\ntime = 2.0\nposition = [0, 2, 0]\n"
        '[[keyframe]]\ntime = 4.0\nposition = [1, 0, 4]\ntarget = "tube"\n'
    )
    cup, tube = load_scripts(path)
    assert (cup.target, tube.target) == ("cup", "tube")
    np.testing.assert_allclose(cup.at(1.0)[0], [0, 1, 0])
    np.testing.assert_allclose(tube.at(1.0)[0], [1, 0, 1])
    assert (cup.duration, tube.duration) == (2.0, 4.0)
    with pytest.raises(ScriptError, match="two.toml: keyframe.target: moves several containers"):
        load_script(path)


def test_a_time_going_back_within_one_target_names_its_keyframe_and_target():
    data = frames((0.0, (0, 0, 0), (0, 0, 0)), (2.0, (1, 0, 0), (0, 0, 0)), (1.0, (1, 0, 0), (0, 0, 0)))
    data["keyframe"][1]["target"] = "tube"
    data["keyframe"][2]["target"] = "tube"
    data["keyframe"].append({"time": 1.0, "position": [0, 0, 0]})  # the cup's own times go on
    with pytest.raises(
        ScriptError, match=r"keyframe\[2\]\.time: 1.0 s does not come after 2.0 \(the last keyframe of tube\)"
    ):
        scripts_from_dict(data, "s.toml")
