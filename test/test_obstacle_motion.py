"""The obstacle node's core without ROS: motion by velocity or closed waypoint loop, file checks."""

from __future__ import annotations

import numpy as np
import pytest

from snake_head_planner.discretize.discretization import rest_joint_positions
from snake_head_planner.model.config import config_dir
from snake_head_planner.model.kinematics import chain_points
from snake_head_sim.node.obstacle_motion import check_clear_of_base, load_obstacles, obstacles_from_list, spheres_at

FAR = [0.0, 0.6, 0.5]  # m, a centre well clear of the robot


def test_velocity_moves_in_a_straight_line():
    (ob,) = obstacles_from_list([{"id": 4, "centre": FAR, "radius": 0.05, "velocity": [0.1, -0.2, 0.05]}])
    assert ob.moves
    for t in (0.0, 0.5, 3.0):
        np.testing.assert_allclose(ob.centre_at(t), np.array(FAR) + t * np.array([0.1, -0.2, 0.05]), atol=1e-12)


def test_waypoint_loop_runs_at_constant_speed_and_closes():
    # a square of 0.4 m sides: 1.6 m a lap, 8 s a lap -> 0.2 m/s, a corner every 2 s
    square = [[0.4, 0.6, 0.5], [0.4, 1.0, 0.5], [0.0, 1.0, 0.5]]
    (ob,) = obstacles_from_list([{"id": 1, "centre": FAR, "radius": 0.05, "waypoints": square, "period": 8.0}])
    corners = [FAR, *square, FAR]
    for k, corner in enumerate(corners):
        np.testing.assert_allclose(ob.centre_at(2.0 * k), corner, atol=1e-12)
    np.testing.assert_allclose(ob.centre_at(1.0), [0.2, 0.6, 0.5], atol=1e-12)  # half way along side 1
    np.testing.assert_allclose(ob.centre_at(8.0 + 5.0), [0.2, 1.0, 0.5], atol=1e-12)  # next lap, side 3
    steps = np.array([ob.centre_at(t) for t in np.linspace(0.0, 8.0, 801)])
    np.testing.assert_allclose(np.linalg.norm(np.diff(steps, axis=0), axis=1), 0.2 * 0.01, atol=1e-9)


def test_still_spheres_do_not_move_and_keep_their_ids():
    obs = obstacles_from_list([{"id": 7, "centre": FAR, "radius": 0.05}, {"centre": [0.1, 0.7, 0.5], "radius": 0.02}])
    assert not any(ob.moves for ob in obs)
    assert [s.id for s in spheres_at(obs, 12.0)] == [7, 2]
    assert spheres_at(obs, 12.0)[0].centre == tuple(FAR)


@pytest.mark.parametrize("entry, words", [
    ({"id": 1, "centre": FAR, "radius": 0.05, "velocity": [0, 0, float("nan")]}, "spheres[0] (sphere 1) velocity"),
    ({"id": 1, "centre": FAR, "radius": 0.05, "waypoints": [[0, 0, 1]]}, "period > 0"),
    ({"id": 1, "centre": FAR, "radius": 0.05, "waypoints": [[0, 0, 1]], "period": 0}, "period > 0"),
    ({"id": 1, "centre": FAR, "radius": 0.05, "waypoints": [], "period": 1}, "non-empty list"),
    ({"id": 1, "centre": FAR, "radius": 0.05, "velocity": [0, 0, 1], "waypoints": [[0, 0, 1]]}, "not both"),
    ({"id": 1, "centre": FAR, "radius": 0.05, "period": 2}, "period needs waypoints"),
    ({"id": 1, "centre": FAR, "radius": -0.05}, "spheres[0]"),
    ({"id": 1, "centre": FAR, "radius": 0.05, "speed": 3}, "unknown keys"),
])
def test_bad_entries_are_named(entry, words):
    with pytest.raises(ValueError) as err:
        obstacles_from_list([entry])
    assert words in str(err.value) and "\n" not in str(err.value)


def test_duplicate_ids_are_refused():
    with pytest.raises(ValueError, match=r"\[1\] repeated"):
        obstacles_from_list([{"id": 1, "centre": FAR, "radius": 0.05}, {"id": 1, "centre": [0, 1, 1], "radius": 0.05}])


def test_a_sphere_in_the_base_is_refused_even_on_its_loop(robot):
    base = chain_points(robot, rest_joint_positions(robot))[: robot.n_base_links + 1]
    on_base = base[3].tolist()
    with pytest.raises(ValueError, match="sphere 2 overlaps the base part"):
        check_clear_of_base(robot, obstacles_from_list([{"id": 2, "centre": on_base, "radius": 0.02}]))
    # starts clear, but its loop passes over joint 3 at 1 cm height
    loop = obstacles_from_list([{"id": 3, "centre": FAR, "radius": 0.02,
                                 "waypoints": [[on_base[0], on_base[1], 0.01]], "period": 4.0}])
    with pytest.raises(ValueError, match=r"sphere 3 overlaps the base part at t = .* of its loop"):
        check_clear_of_base(robot, loop)
    check_clear_of_base(robot, obstacles_from_list([{"id": 4, "centre": FAR, "radius": 0.05}]))


def test_files_name_themselves_and_the_entry(robot, tmp_path):
    good = load_obstacles(config_dir() / "scenarios" / "paper_obstacles.yaml", robot)
    assert [ob.sphere.id for ob in good] == [1, 2, 3] and not any(ob.moves for ob in good)
    bad = tmp_path / "bad.yaml"
    bad.write_text("- {id: 1, centre: [0, 0.6, 0.5], radius: 0.05}\n- {id: 2, centre: [0, 0.6, .nan], radius: 0.05}\n")
    with pytest.raises(ValueError, match=rf"obstacle file {bad}: spheres\[1\]"):
        load_obstacles(bad, robot)
    bad.write_text("- {id: 1, centre: [0, 0.6, 0.5]\n")
    with pytest.raises(ValueError, match=rf"{bad}: not valid YAML"):
        load_obstacles(bad, robot)
    with pytest.raises(ValueError, match="cannot read obstacle file"):
        load_obstacles(tmp_path / "missing.yaml", robot)
