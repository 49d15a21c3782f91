"""The sphere model (planning.spheres) against the meshes it stands for, and its RRT-Connect (sphere_planner)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from remodel_common.errors import ConfigurationError
from remodel_grasp.errors import PlanningTimeoutError
from remodel_grasp.planning.ik import solve_ik
from remodel_grasp.planning.panda_model import READY_CONFIGURATION, PandaModel, load_scene
from remodel_grasp.planning.sphere_planner import SpherePlanner, SpherePlannerOptions, _Tree
from remodel_grasp.planning.spheres import (
    SphereModel,
    SphereOptions,
    _forward,
    _local_reach,
    _plane_bound,
    hull_surface_samples,
)

BENCH_SCENES = Path(__file__).resolve().parents[2] / "bench" / "scenes"


@pytest.fixture(scope="module")
def panda() -> PandaModel:
    return PandaModel(load_scene())


@pytest.fixture(scope="module")
def spheres(panda) -> SphereModel:
    return SphereModel(panda)


def free_configurations(panda: PandaModel, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < count:
        q = panda.random_configuration(rng)
        if not panda.in_collision(q):
            found.append(q)
    return np.array(found)


def test_every_body_lies_inside_its_spheres_less_the_padding(panda, spheres):
    # The guarantee everything rests on: points of each body's hull, placed by Pinocchio, are covered.
    rng = np.random.default_rng(0)
    padding = spheres.options.padding_m
    for q in [READY_CONFIGURATION, *(panda.random_configuration(rng) for _ in range(5))]:
        pin.updateGeometryPlacements(panda.model, panda.data, panda.geometry, panda.geometry_data, q)
        centres = spheres.sphere_centres(q)
        for body, name in enumerate(spheres.body_names):
            gid = panda.geometry.getGeometryId(name)
            placement = panda.geometry_data.oMg[gid]
            points = hull_surface_samples(panda.geometry.geometryObjects[gid].geometry, 0.002)
            world = points @ placement.rotation.T + placement.translation
            first, last = spheres.body_first_sphere[body], spheres.body_first_sphere[body + 1]
            gaps = np.linalg.norm(world[:, None, :] - centres[None, first:last], axis=2) - (
                spheres.sphere_radius[first:last] - padding
            )
            assert np.max(np.min(gaps, axis=1)) <= 0.0, f"{name} sticks out of its spheres at {q.round(2)}"


def test_a_configuration_the_spheres_call_free_never_collides(panda, spheres):
    rng = np.random.default_rng(1)
    qs = np.array([panda.random_configuration(rng) for _ in range(400)])
    free = spheres.configs_free(qs)
    colliding = np.array([panda.in_collision(q) for q in qs])
    assert not np.any(free & colliding)
    # ... and it is not blind: most collision-free configurations are free for it (the rest are within 5 mm).
    assert free.sum() > 0.9 * (~colliding).sum()
    near = [spheres.clearance_m(q) for q in qs[~free & ~colliding]]
    assert all(d <= spheres.options.min_clearance_m for d in near)


def test_a_free_segment_is_free_between_its_samples_too(panda, spheres):
    qs = free_configurations(panda, 40, seed=2)
    checked = 0
    for q_a, q_b in zip(qs[::2], qs[1::2], strict=True):
        if spheres.segment_free(q_a, q_b):
            checked += 1
            assert panda.segment_valid(q_a, q_b, 0.001)
    assert checked >= 5


def test_a_chains_reach_bounds_the_motion_of_the_bodies_it_carries(spheres):
    # The bound behind a step near an obstacle: bodies carried by joints up to J move no more than the sum
    # of |dq_j| times row J of the chain reach (the joints beyond J do not move them at all).
    rng = np.random.default_rng(11)
    for _ in range(50):
        q = rng.uniform(-2.5, 2.5, spheres.dof)
        dq = rng.normal(size=spheres.dof) * 0.02
        moved = np.linalg.norm(spheres.sphere_centres(q + dq) - spheres.sphere_centres(q), axis=1)
        for chain in range(spheres.dof):
            carried = (spheres.sphere_joint >= 0) & (spheres.sphere_joint <= chain)
            bound = float(np.abs(dq) @ spheres.chain_reach_m[chain])
            assert np.max(moved[carried]) <= bound
        assert np.all(spheres.chain_reach_m[0, 1:] == 0.0)  # the first link moves with the first joint only
    np.testing.assert_allclose(spheres.chain_reach_m[-1], spheres.reach_m)


def test_segments_grazing_obstacles_are_free_only_where_the_meshes_are():
    # Near the shelf the walk steps by the meshes' distance (and by their separating planes between
    # queries), bounded per chain: free must mean free densely.
    panda = PandaModel(load_scene(BENCH_SCENES / "shelf.yaml"))
    spheres = SphereModel(panda)
    without_planes = SphereModel(panda, SphereOptions(separating_planes=False))
    rng = np.random.default_rng(12)
    free = refused = decided_by_meshes = 0
    while free < 12:
        q = panda.random_configuration(rng)
        if not 0.006 < spheres.clearance_m(q) < 0.03:
            continue
        q_to = np.clip(q + rng.normal(size=panda.dof) * 0.15, panda.lower_limits, panda.upper_limits)
        spheres.mesh_checks = 0
        if not spheres.segment_free(q, q_to):
            refused += 1
            continue
        free += 1
        decided_by_meshes += spheres.mesh_checks > 0
        assert panda.segment_valid(q, q_to, 0.0005)
        assert without_planes.segment_free(q, q_to)
    assert refused > 0 and decided_by_meshes >= 6
    # The planes stood in for most of the meshes' queries.
    assert spheres.plane_checks > 0
    assert spheres.mesh_checks + without_planes.mesh_checks > 0


def placed_frames(spheres: SphereModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rotations, origins = np.empty((spheres.dof, 3, 3)), np.empty((spheres.dof, 3))
    _forward(np.asarray(q, dtype=float), spheres.joint_rotations, spheres.joint_translations, rotations, origins)
    return rotations, origins


def test_a_separating_plane_bounds_the_meshes_distance_and_is_exact_along_their_normal():
    # The bound a walk steps by between the meshes' queries: over boxes, the cylinder of the camera mount
    # and pairs of robot bodies, never above coal's distance, equal to it along coal's own normal.
    panda = PandaModel(load_scene(BENCH_SCENES / "cluttered.yaml"))
    spheres = SphereModel(panda)
    rng = np.random.default_rng(21)
    kinds_seen = set()
    for q in free_configurations(panda, 20, seed=22):
        rotations, origins = placed_frames(spheres, q)
        pairs = np.arange(len(panda.geometry.collisionPairs))
        distances, normals = panda.pair_separations_m(q, pairs)
        tilted = normals + rng.normal(size=normals.shape) * 0.2
        tilted /= np.linalg.norm(tilted, axis=1, keepdims=True)
        args = (spheres.pair_kind, spheres.pair_first, spheres.pair_second, spheres.body_joint, spheres.vertex_local,
                spheres.body_first_vertex, spheres.obstacle_shape, spheres.obstacle_rotation,
                spheres.obstacle_translation, spheres.obstacle_size, rotations, origins)  # fmt: skip
        for pair in pairs:
            exact = _plane_bound(int(pair), normals, *args)
            assert exact <= distances[pair] + 1e-9
            assert _plane_bound(int(pair), tilted, *args) <= distances[pair] + 1e-9
            assert _plane_bound(int(pair), -normals, *args) == pytest.approx(exact)
            if distances[pair] < 0.1:  # far off, coal's GJK stops early (its normal a little off, 1e-3)
                assert exact == pytest.approx(distances[pair], abs=2e-5)
                kinds_seen.add(int(spheres.pair_kind[pair]))
    assert kinds_seen == {0, 1}
    assert 1 in spheres.obstacle_shape  # the camera mount's post: a cylinder


def test_a_joints_reach_from_its_axis_bounds_the_motion_near_a_configuration(spheres):
    # The walks' step: while every point moves at most delta, the bodies carried by joints up to J move no
    # more than sum |dq_j| (reach of row J from joint j's axis + 2 delta), the reach taken at the start.
    rng = np.random.default_rng(23)
    tighter = 0
    for _ in range(40):
        q = rng.uniform(spheres.panda.lower_limits, spheres.panda.upper_limits)
        rotations, origins = placed_frames(spheres, q)
        work = np.empty((len(spheres.body_joint), 3))
        for b, j in enumerate(spheres.body_joint):
            work[b] = spheres.body_centre[b] if j < 0 else origins[j] + rotations[j] @ spheres.body_centre[b]
        local = np.empty((spheres.dof, spheres.dof))
        _local_reach(work, rotations, origins, spheres.body_joint, spheres.body_radius, local)
        dq = rng.normal(size=spheres.dof) * 0.05
        delta = float(np.abs(dq) @ spheres.reach_m)
        moved = np.linalg.norm(spheres.sphere_centres(q + dq) - spheres.sphere_centres(q), axis=1)
        for chain in range(spheres.dof):
            carried = (spheres.sphere_joint >= 0) & (spheres.sphere_joint <= chain)
            assert np.max(moved[carried]) <= np.abs(dq) @ (local[chain] + 2.0 * delta)
        # Measured from the axis, not from the joint's origin: never more, and for some joints much less.
        from_origin = np.zeros(spheres.dof)
        for b, j in enumerate(spheres.body_joint):
            for k in range(j + 1):
                from_origin[k] = max(from_origin[k], np.linalg.norm(work[b] - origins[k]) + spheres.body_radius[b])
        assert np.all(local[-1] <= from_origin + 1e-12)
        tighter += np.any(local[-1] < from_origin - 0.05)
    assert tighter >= 30


def test_a_segment_through_the_table_is_refused_and_costs_few_checks(panda, spheres):
    into_table = READY_CONFIGURATION.copy()
    into_table[1], into_table[3] = 1.2, -1.5
    spheres.checks = spheres.mesh_checks = 0
    assert not spheres.segment_free(READY_CONFIGURATION, into_table)
    assert spheres.checks + spheres.mesh_checks < 40
    assert spheres.segment_free(READY_CONFIGURATION, READY_CONFIGURATION + 0.05)


def test_the_pairs_are_the_meshes_pairs(panda, spheres):
    # The SRDF's self-collision filter and the table's `touches` carry over: link0 on the table is fine.
    names = [g.name for g in panda.geometry.geometryObjects]
    checked = {(names[p.first], names[p.second]) for p in panda.geometry.collisionPairs}
    assert ("panda_link0_0", "table") not in checked and ("table", "panda_link0_0") not in checked
    assert len(spheres.body_pairs) + len(spheres.obstacle_pairs) == len(checked)
    assert spheres.pair_is_self.sum() == len(spheres.body_pairs)


def test_bad_sphere_options_are_refused():
    with pytest.raises(ConfigurationError, match="padding_m"):
        SphereOptions(padding_m=0.0).validated()
    with pytest.raises(ConfigurationError, match="spheres_per_link"):
        SphereOptions(spheres_per_link=0).validated()
    with pytest.raises(ConfigurationError, match="plane_refresh_ratio"):
        SphereOptions(plane_refresh_ratio=1.5).validated()
    with pytest.raises(ConfigurationError, match="range_rad"):
        SpherePlannerOptions(range_rad=-1.0).validated()
    with pytest.raises(ConfigurationError, match="corner_fractions"):
        SpherePlannerOptions(corner_fractions=(0.7, 1.5)).validated()


def test_scene_files_extend_others_and_are_checked(tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text(
        "extends: default\nobjects:\n  - {name: post, shape: box, size: [0.1, 0.1, 0.5], xyz: [0, 0.6, 0]}\n"
    )
    top = tmp_path / "top.yaml"
    top.write_text(
        "extends: [base.yaml]\nobjects:\n  - {name: lid, shape: box, size: [0.1, 0.1, 0.01], xyz: [0.5, 0, 1]}\n"
    )
    names = [o.name for o in load_scene(top)]
    assert names[:2] == ["table", "cable_support_left"] and names[-2:] == ["post", "lid"]
    loop = tmp_path / "loop.yaml"
    loop.write_text("extends: loop.yaml\n")
    with pytest.raises(ConfigurationError, match="extends itself"):
        load_scene(loop)
    twice = tmp_path / "twice.yaml"
    twice.write_text("extends: default\nobjects:\n  - {name: table, shape: box, size: [1, 1, 1], xyz: [0, 0, 0]}\n")
    with pytest.raises(ConfigurationError, match="unique, table repeat"):
        load_scene(twice)


@pytest.mark.parametrize("lazy", [True, False])
@pytest.mark.parametrize("scene", ["shelf", "cluttered"])
def test_the_planner_finds_clear_paths_where_the_straight_line_collides(scene, lazy):
    panda = PandaModel(load_scene(BENCH_SCENES / f"{scene}.yaml"))
    planner = SpherePlanner(panda, seed=4, options=SpherePlannerOptions(timeout_s=5.0, lazy_edges=lazy))
    rng = np.random.default_rng(5)
    planned = 0
    while planned < 3:
        q_a, q_b = free_configurations(panda, 2, seed=int(rng.integers(1 << 30)))
        if panda.segment_valid(q_a, q_b, 0.005):
            continue
        path = planner.plan(q_a, q_b)
        planned += 1
        np.testing.assert_allclose(path[[0, -1]], [q_a, q_b])
        assert len(path) > 2 and panda.path_valid(path, 0.002)
        assert lazy or planner.cut_edges == 0


def test_lazy_edges_found_blocked_are_cut_and_the_trees_grow_on():
    # A thin board between the probes of a long edge: the lazy check passes, the walk does not.
    panda = PandaModel(load_scene(BENCH_SCENES / "shelf.yaml"))
    planner = SpherePlanner(panda, seed=0, options=SpherePlannerOptions(timeout_s=5.0, range_rad=2.5))
    rng = np.random.default_rng(8)
    cuts = planned = 0
    while planned < 12 and cuts == 0:
        q_a, q_b = free_configurations(panda, 2, seed=int(rng.integers(1 << 30)))
        if panda.segment_valid(q_a, q_b, 0.005):
            continue
        path = planner.plan(q_a, q_b)
        planned += 1
        cuts += planner.cut_edges
        assert panda.path_valid(path, 0.002)
    assert cuts > 0


def test_a_tree_cut_drops_the_node_and_all_grown_from_it():
    tree = _Tree(np.zeros(2))
    a = tree.add(np.array([1.0, 0.0]), 0)
    b = tree.add(np.array([2.0, 0.0]), a)
    c = tree.add(np.array([0.0, 1.0]), 0)
    tree.add(np.array([3.0, 0.0]), b)
    tree.cut(a)
    assert tree.nearest(np.array([2.9, 0.0])) == 0  # a, b and b's child are gone
    assert tree.nearest(np.array([0.1, 0.9])) == c
    assert tree.branch(c)[-1].tolist() == [0.0, 0.0]


def test_a_corner_in_open_space_is_cut_and_the_path_stays_free(panda):
    planner = SpherePlanner(panda)
    corner = READY_CONFIGURATION + np.array([0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    path = np.stack([READY_CONFIGURATION, corner, corner + np.array([0.0, 0.0, 0.0, 0.0, 0.6, 0.0, 0.0])])
    cut = planner._cut_corners(path)
    assert len(cut) == 4 and not np.any(np.all(np.isclose(cut, corner), axis=1))
    np.testing.assert_allclose(cut[1], corner + (path[0] - corner) * 0.7)
    assert planner.spheres.path_free(cut)
    # Where no cut is free, the corner stays as it was.
    planner._free = lambda q_from, q_to: False  # type: ignore[method-assign]
    np.testing.assert_array_equal(planner._cut_corners(path), path)


def _with_post(tmp_path: Path, x_m: float, y_m: float, z_m: float) -> PandaModel:
    scene = tmp_path / f"post_{x_m:.4f}.yaml"
    scene.write_text(
        "extends: default\nobjects:\n"
        f"  - {{name: near_post, shape: box, size: [0.02, 0.02, 0.3], xyz: [{x_m}, {y_m}, {z_m}]}}\n"
    )
    return PandaModel(load_scene(scene))


def test_an_end_nearer_than_the_clearance_may_still_be_left(tmp_path):
    # A post 3 mm in front of the hand in the ready pose, nearer than the 5 mm paths keep.
    x, y, z = PandaModel(load_scene()).tcp_pose(READY_CONFIGURATION).translation
    offset = 0.2
    for _ in range(4):  # slide the post in until the meshes are 3 mm apart
        near = _with_post(tmp_path, x + offset, y, z)
        spheres = SphereModel(near)
        offset -= spheres.clearance_m(READY_CONFIGURATION) - 0.003
    assert spheres.clearance_m(READY_CONFIGURATION) == pytest.approx(0.003, abs=2e-4)
    assert not spheres.config_free(READY_CONFIGURATION)  # too near for the usual clearance
    goal = solve_ik(near, pin.SE3(near.tcp_pose(READY_CONFIGURATION).rotation, np.array([x - 0.15, y, z])),
                    READY_CONFIGURATION, np.random.default_rng(0)).q  # fmt: skip
    path = SpherePlanner(near, spheres).plan(READY_CONFIGURATION, goal)
    assert near.path_valid(path, 0.002)
    assert min(spheres.clearance_m(q) for q in path[1:]) >= 0.0015


def test_an_enclosed_goal_times_out(panda):
    planner = SpherePlanner(panda, options=SpherePlannerOptions(timeout_s=0.05))
    inside = READY_CONFIGURATION.copy()
    inside[1], inside[3] = 1.2, -1.5  # in the table: nothing reaches it
    with pytest.raises(PlanningTimeoutError, match="no path"):
        planner.plan(READY_CONFIGURATION, inside)
