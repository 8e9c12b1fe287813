import pickle

import numpy as np
import pinocchio as pin
import pytest

import ftsmc
from ftsmc import RobotLoadError, ShapeError, UnknownNameError, paper_two_link, two_link_parameters


@pytest.mark.parametrize("nominal", [False, True])
def test_two_link_matches_closed_form(nominal):
    robot = paper_two_link(nominal=nominal)
    cf = two_link_parameters(nominal=nominal)
    rng = np.random.default_rng(7)
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 2) * 3
        v = rng.normal(0, 5, 2)
        np.testing.assert_allclose(robot.mass_matrix(q), cf.M(q), atol=1e-10, rtol=0)
        np.testing.assert_allclose(robot.gravity(q), cf.G(q), atol=1e-10, rtol=0)
        np.testing.assert_allclose(robot.nonlinear_effects(q, v) - robot.gravity(q), cf.Cv(q, v), atol=1e-10, rtol=0)
        # and the forward dynamics agree with M^-1 (tau - Cv - G)
        tau = rng.normal(0, 10, 2)
        np.testing.assert_allclose(
            robot.forward_dynamics(q, v, tau), np.linalg.solve(cf.M(q), tau - cf.Cv(q, v) - cf.G(q)), atol=1e-10
        )


def test_two_link_masses_and_armature():
    t, n = paper_two_link(False), paper_two_link(True)
    assert isinstance(t.model, pin.Model)
    assert [t.model.inertias[i].mass for i in (1, 2)] == [0.5, 1.5]
    assert [n.model.inertias[i].mass for i in (1, 2)] == pytest.approx([0.4, 1.2])
    np.testing.assert_array_equal(t.model.armature, [5.0, 5.0])
    assert t.model.gravity.linear[2] == -9.8


@pytest.mark.parametrize("name,nv", [("ur5", 6), ("panda", 7), ("two_link", 2)])
def test_load_by_name(name, nv):
    robot = ftsmc.load_robot(name)
    assert isinstance(robot.model, pin.Model) and robot.nv == nv
    q = robot.neutral()
    M = robot.mass_matrix(q)
    np.testing.assert_allclose(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # cross-check: rnea(q, v, aba(q, v, tau)) == tau
    v = np.linspace(-1, 1, nv)
    tau = np.linspace(2, -3, nv)
    np.testing.assert_allclose(robot.inverse_dynamics(q, v, robot.forward_dynamics(q, v, tau)), tau, atol=1e-9)


def test_load_by_urdf_path(tmp_path):
    import ftsmc.robots as R

    path = R._two_link_dir() / "two_link.urdf"
    robot = ftsmc.load_robot(path)
    assert robot.nv == 2 and robot.source["urdf"] == str(path)


def test_unknown_robot_lists_names():
    with pytest.raises(UnknownNameError, match=r"unknown robot 'ur55'; choose one of: double_pendulum, panda, .*ur5"):
        ftsmc.load_robot("ur55")


def test_malformed_urdf(tmp_path):
    p = tmp_path / "bad.urdf"
    p.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(RobotLoadError, match=r"malformed URDF .*bad.urdf: mismatched tag"):
        ftsmc.load_robot(p)
    p.write_text("<notarobot/>")
    with pytest.raises(RobotLoadError, match=r"root element is <notarobot>, expected <robot>"):
        ftsmc.load_robot(p)


def test_missing_mesh(tmp_path):
    p = tmp_path / "arm.urdf"
    p.write_text("""<robot name="arm"><link name="base"><visual><geometry>
      <mesh filename="package://nowhere/meshes/base.stl"/></geometry></visual></link></robot>""")
    missing = ftsmc.robots.missing_meshes(p)
    assert len(missing) == 1 and missing[0].startswith(
        "package://nowhere/meshes/base.stl: package 'nowhere' not found (searched: "
    )
    assert str(tmp_path) in missing[0]


def test_missing_file():
    with pytest.raises(RobotLoadError, match="URDF file not found"):
        ftsmc.load_robot("/no/such/arm.urdf")


def test_perturbed_scales_mass_and_adds_payload():
    ur5 = ftsmc.load_robot("ur5")
    heavy = ur5.perturbed(mass_scale=1.2, payload=2.0)
    assert heavy.total_mass() == pytest.approx(1.2 * ur5.total_mass() + 2.0)
    q = np.array([0.1, -1.0, 1.2, -0.5, 0.3, 0.0])
    # gravity grows; the nominal model is left alone
    assert np.linalg.norm(heavy.gravity(q)) > np.linalg.norm(ur5.gravity(q))
    assert ur5.total_mass() == pytest.approx(ftsmc.load_robot("ur5").total_mass())
    # payload alone at the tool: gravity difference equals the payload's Jacobian-transpose force
    pay = ur5.perturbed(payload=2.0)
    m, d = ur5.model, ur5.data
    fid = m.getFrameId("tool0")
    pin.computeJointJacobians(m, d, q)
    pin.updateFramePlacements(m, d)
    J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    np.testing.assert_allclose(pay.gravity(q) - ur5.gravity(q), J.T @ (2.0 * -m.gravity.linear), atol=1e-9)


def test_perturbed_rejects_bad_values():
    r = paper_two_link()
    with pytest.raises(ValueError, match="mass_scale must be > 0; got -1"):
        r.perturbed(mass_scale=-1)
    with pytest.raises(ShapeError, match="mass_scale: expected 2 per-body factors, got 3"):
        r.perturbed(mass_scale=[1, 1, 1])
    with pytest.raises(ValueError, match="payload must be >= 0; got -2"):
        r.perturbed(payload=-2)


def test_check_q_message():
    with pytest.raises(ShapeError, match="q0: expected 6 joint values, got 3"):
        ftsmc.load_robot("ur5").check_q([0, 0, 0], "q0")


def test_robot_pickles():
    r = paper_two_link(True)
    r2 = pickle.loads(pickle.dumps(r))
    q = np.array([0.3, 0.2])
    np.testing.assert_array_equal(r2.mass_matrix(q), r.mass_matrix(q))
    assert r2.name == r.name


def test_unknown_end_effector_frame():
    with pytest.raises(UnknownNameError, match="unknown frame 'hand'; choose one of: universe"):
        ftsmc.Robot(paper_two_link().model, end_effector="hand")
