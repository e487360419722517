"""Every bad input raises a robodyn error whose message names the culprit."""

import numpy as np
import pytest

import robodyn
from robodyn import DataError, ModelError, URDFError

GOOD_LINK = '<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'


def urdf(*elements, links=("a", "b", "c")):
    body = "\n".join([GOOD_LINK.format(n=n) for n in links] + list(elements))
    return f'<?xml version="1.0"?>\n<robot name="bad">\n{body}\n</robot>\n'


def joint(name, parent, child, jtype="revolute"):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
            f'<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')


def test_malformed_xml_names_file_and_line(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text('<?xml version="1.0"?>\n<robot name="x">\n  <link name="a">\n</robot>\n')
    with pytest.raises(URDFError, match=r"broken\.urdf:4: malformed XML"):
        robodyn.Model.from_urdf(str(path))


def test_link_with_two_parents():
    with pytest.raises(URDFError, match=r"link 'c' has two parents: joint 'j2'.*joint 'j3'"):
        robodyn.Model.from_urdf(urdf(joint("j2", "a", "c"), joint("j1", "a", "b"), joint("j3", "b", "c")))


def test_cycle():
    with pytest.raises(URDFError, match=r"cycle"):
        robodyn.Model.from_urdf(urdf(joint("j1", "a", "b"), joint("j2", "b", "c"), joint("j3", "c", "a")))


def test_cycle_beside_a_root():
    with pytest.raises(URDFError, match=r"links \['c', 'd'\] form a cycle"):
        robodyn.Model.from_urdf(urdf(joint("j1", "a", "b"), joint("j2", "d", "c"), joint("j3", "c", "d"),
                                     links=("a", "b", "c", "d")))


def test_missing_parent_or_child_suggests_names():
    with pytest.raises(URDFError, match=r"<urdf string>:\d+: joint 'j2': unknown parent link 'bb'; did you mean 'b'"):
        robodyn.Model.from_urdf(urdf(joint("j1", "a", "b"), joint("j2", "bb", "c")))
    with pytest.raises(URDFError, match=r"joint 'j1': unknown child link 'x'"):
        robodyn.Model.from_urdf(urdf(joint("j1", "a", "x")))
    with pytest.raises(URDFError, match=r"<joint name='j1'>: missing <child link=...>"):
        robodyn.Model.from_urdf(urdf('<joint name="j1" type="fixed"><parent link="a"/></joint>'))


def test_unknown_joint_type_names_the_joint():
    with pytest.raises(URDFError, match=r":\d+: <joint name='j1'>: unknown joint type 'ball'"):
        robodyn.Model.from_urdf(urdf(joint("j1", "a", "b", "ball"), joint("j2", "b", "c")))


def inertial_link(name, mass, ixx=0.1, iyy=0.1, izz=0.1, xyz="0 0 0"):
    return (f'<link name="{name}"><inertial><origin xyz="{xyz}"/><mass value="{mass}"/><inertia ixx="{ixx}" ixy="0" '
            f'ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>')


def test_negative_mass_names_the_link_and_line():
    text = urdf(joint("j1", "a", "b"), joint("j2", "b", "heavy"), inertial_link("heavy", -1), links=("a", "b"))
    with pytest.raises(URDFError, match=r"<urdf string>:7: link 'heavy': mass -1 kg is negative"):
        robodyn.Model.from_urdf(text)
    # explicit opt-out loads it; the model still reports the problem
    model = robodyn.Model.from_urdf(text, check_inertia=False)
    assert any("heavy" in p for p in model.validate())


def test_non_physical_inertias_are_all_reported():
    not_psd = inertial_link("flat", 1, ixx=-0.1)
    triangle = inertial_link("rod", 1, ixx=0.01, iyy=0.01, izz=0.5)
    text = urdf(joint("j1", "a", "b"), joint("j2", "b", "flat"), joint("j3", "b", "rod"), not_psd, triangle,
                links=("a", "b"))
    with pytest.raises(URDFError) as err:
        robodyn.Model.from_urdf(text)
    msg = str(err.value)
    assert "link 'flat'" in msg and "not positive semi-definite" in msg
    assert "link 'rod'" in msg and "violate the triangle inequality" in msg


def test_triangle_inequality_has_a_tolerance_for_rounding():
    """A thin rod's principal moments (a, a, ~0) written with 12 digits pass; 1% over fails."""
    for izz, ok in ((0.2 * (1 + 1e-12), True), (0.202, False)):
        text = urdf(joint("j1", "a", "b"), joint("j2", "b", "rod"),
                    inertial_link("rod", 1, ixx=0.1, iyy=0.1, izz=izz), links=("a", "b"))
        if ok:
            assert robodyn.Model.from_urdf(text).nbodies == 2
        else:
            with pytest.raises(URDFError, match="link 'rod'.*triangle inequality"):
                robodyn.Model.from_urdf(text)


def test_point_mass_tip_and_massless_sensor_frame_load_by_default(recwarn):
    """The two public-arm cases: a 1e-4 kg gripper tip with zero rotational inertia on a moving joint,
    and a force-sensor link with zero mass and inertia fixed to a body with mass."""
    tip = inertial_link("tip", 1e-4, ixx=0, iyy=0, izz=0, xyz="0.05 0 0")
    text = urdf(joint("j1", "a", "b"), joint("j2", "b", "tip"), joint("ft", "b", "sensor", "fixed"), tip,
                '<link name="sensor"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" '
                'izz="0"/></inertial></link>', links=("a", "b"))
    model = robodyn.Model.from_urdf(text)
    assert model.body_names == ("b", "tip") and "sensor" in model.frame_names
    assert not [w for w in recwarn if "inertia" in str(w.message)]
    M = robodyn.mass_matrix(model, np.array([0.3, -0.7]))
    assert np.linalg.eigvalsh(M).min() > 0


def test_massless_body_carrying_mass_is_fine():
    text = urdf(joint("j1", "a", "empty"), joint("j2", "empty", "b").replace('xyz="0 0 1"', 'xyz="1 0 0"'),
                '<link name="empty"/>', links=("a", "b"))
    model = robodyn.Model.from_urdf(text)
    assert model.nbodies == 2 and np.linalg.eigvalsh(robodyn.mass_matrix(model, np.zeros(2))).min() > 0


def test_massless_moving_leaf_is_refused_with_link_and_line():
    text = urdf(joint("j1", "a", "b"), joint("j2", "b", "empty"), '<link name="empty"/>', links=("a", "b"))
    with pytest.raises(URDFError, match=r"<urdf string>:7: body 'empty' \(joint 'j2'\): it has no inertia along the "
                                        r"revolute joint's motion, so the mass matrix is singular"):
        robodyn.Model.from_urdf(text)
    assert robodyn.Model.from_urdf(text, allow_massless=True).nbodies == 2


def test_point_mass_on_the_joint_axis_is_singular():
    on_axis = inertial_link("tip", 0.1, ixx=0, iyy=0, izz=0, xyz="0 0 0.05")  # the joint turns about z
    text = urdf(joint("j1", "a", "b"), joint("j2", "b", "tip"), on_axis, links=("a", "b"))
    with pytest.raises(URDFError, match=r"body 'tip' \(joint 'j2'\).*singular"):
        robodyn.Model.from_urdf(text)


def test_inertia_without_mass_warns_with_link_and_line():
    text = urdf(joint("j1", "a", "b"), joint("j2", "b", "spinner"), inertial_link("spinner", 0), links=("a", "b"))
    with pytest.warns(UserWarning, match=r"<urdf string>:\d+: body 'spinner' has rotational inertia but no mass"):
        model = robodyn.Model.from_urdf(text)
    assert model.nbodies == 2


def test_bad_numbers_name_the_element():
    text = urdf(joint("j1", "a", "b").replace("<axis", '<origin xyz="0 0"/><axis'))
    with pytest.raises(URDFError, match=r"<origin>: attribute xyz='0 0' must be 3 finite number"):
        robodyn.Model.from_urdf(text)
    text = urdf(joint("j1", "a", "b").replace('effort="1"', 'effort="lots"'))
    with pytest.raises(URDFError, match=r"<limit>: attribute effort='lots' is not a number"):
        robodyn.Model.from_urdf(text)
    for attr in ("lower", "velocity"):  # NaN is not read as 'unlimited'
        text = urdf(joint("j1", "a", "b").replace(f'{attr}="1"' if attr == "velocity" else 'lower="-1"', f'{attr}="nan"'))
        with pytest.raises(URDFError, match=rf"<limit>: attribute {attr}='nan' is not a number"):
            robodyn.Model.from_urdf(text)


def test_zero_axis():
    with pytest.raises(URDFError, match=r"joint 'j1': axis .* is not a nonzero 3-vector"):
        robodyn.Model.from_urdf(urdf(joint("j1", "a", "b").replace('xyz="0 0 1"', 'xyz="0 0 0"')))


BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
<!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">]>
<robot name="&lol2;"><link name="a"/></robot>"""

EXTERNAL = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<robot name="x"><link name="&secret;"/></robot>"""


@pytest.mark.parametrize("text", [BILLION_LAUGHS, EXTERNAL])
def test_malicious_xml_is_refused(text):
    with pytest.raises(URDFError, match="refused"):
        robodyn.Model.from_urdf(text)


def test_root_must_be_robot_and_file_must_exist(tmp_path):
    with pytest.raises(URDFError, match="root element must be <robot>"):
        robodyn.Model.from_urdf('<?xml version="1.0"?><sdf/>')
    with pytest.raises(URDFError, match="URDF file not found: .*missing.urdf"):
        robodyn.Model.from_urdf(str(tmp_path / "missing.urdf"))


@pytest.mark.parametrize("row,message", [
    ([0.1, 0.0, 0.2], r"DH row 1 has 3 entries"),
    ([0.1, 0.0, 0.2, 0.0, "r", 9], r"DH row 1 has 6 entries"),
    ([0.1, 0.0, "x", 0.0], r"DH row 1: d = 'x' is not a number"),
    ([0.1, 0.0, np.nan, 0.0], r"DH row 1: d = nan is not finite"),
    ([0.1, 0.0, 0.2, 0.0, "ball"], r"DH row 1: joint 'ball'"),
    ({"a": 0.1, "alpha": 0.0, "d": 0.1}, r"DH row 1: missing \['theta'\]"),
])
def test_bad_dh_rows_name_the_row(row, message):
    with pytest.raises(ModelError, match=message):
        robodyn.Model.from_dh([[0.0, 0.0, 0.1, 0.0], row])


def test_dh_inertial_parameters_of_the_wrong_size_or_unphysical():
    with pytest.raises(ModelError, match="needs 20 inertial parameters, got 10"):
        robodyn.Model.from_dh([[0, 0, 0, 0], [0, 0, 0, 0]], inertial_parameters=np.ones(10))
    with pytest.raises(ModelError, match=r"(?s)DH table: .*body 'link1': mass -1 kg"):
        robodyn.Model.from_dh([[0, 0, 0, 0]], inertial_parameters=[-1, 0, 0, 0, 1, 0, 1, 0, 0, 1])


def test_arrays_of_the_wrong_shape():
    model = robodyn.load("panda")
    with pytest.raises(DataError, match=r"q has shape \(6,\); expected \(7,\) for one sample or \(N, 7\)"):
        robodyn.frame_pose(model, np.zeros(6), "panda_hand")
    with pytest.raises(DataError, match=r"q has shape \(2, 3, 7\)"):
        robodyn.forward_kinematics(model, np.zeros((2, 3, 7)))
    with pytest.raises(DataError, match=r"q must be an array of numbers"):
        robodyn.frame_jacobian(model, "seven", "panda_hand")


def test_nan_and_inf_name_the_sample_and_joint():
    model = robodyn.load("panda")
    q = np.zeros((4, 7))
    q[2, 3] = np.nan
    with pytest.raises(DataError, match=r"q is not finite in sample 2: coordinate 'panda_joint4' = nan"):
        robodyn.forward_kinematics(model, q)
    v = np.zeros(7)
    v[6] = np.inf
    with pytest.raises(DataError, match=r"v is not finite: coordinate 'panda_joint7' = inf"):
        robodyn.frame_velocity(model, np.zeros(7), v, "panda_hand")


def test_batches_with_mismatched_lengths():
    model = robodyn.load("panda")
    with pytest.raises(DataError, match=r"different lengths \(q: 3, v: 4\)"):
        robodyn.frame_velocity(model, np.zeros((3, 7)), np.zeros((4, 7)), "panda_hand")


def test_unknown_robot_and_frame_names_suggest_the_nearest():
    with pytest.raises(DataError, match=r"unknown robot or scene 'pandaa'; did you mean 'panda'"):
        robodyn.load("pandaa")
    model = robodyn.load("panda")
    with pytest.raises(ModelError, match=r"unknown frame .*'panda_hnd'; did you mean 'panda_hand'"):
        robodyn.frame_pose(model, np.zeros(7), "panda_hnd")
    with pytest.raises(DataError, match=r"reference must be 'world', 'local' or 'aligned'"):
        robodyn.frame_jacobian(model, np.zeros(7), "panda_hand", reference="global")


def test_builder_rejects_bad_joints():
    b = robodyn.ModelBuilder("x")
    b.add_link("a")
    with pytest.raises(ModelError, match=r"joint 'j': lower limit 2.0 exceeds upper limit 1.0"):
        b.add_joint("j", "revolute", "a", "b", lower=2.0, upper=1.0)
    with pytest.raises(ModelError, match=r"joint 'j': unknown joint type 'hinge'"):
        b.add_joint("j", "hinge", "a", "b")
    with pytest.raises(ModelError, match=r"link 'a' is defined twice"):
        b.add_link("a")
