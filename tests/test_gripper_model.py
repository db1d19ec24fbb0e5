"""The gripper model: the committed default SDF cannot drift from its generator, and it parses."""

from pathlib import Path

import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from tacman_drake.gripper import GelParams, GripperParams, make_gripper_sdf

MODEL = Path(__file__).resolve().parent.parent / "models" / "gripper" / "gripper.sdf"


def test_committed_sdf_matches_generator():
    # Regenerate with:
    #   python -c "from tacman_drake.gripper import write_default_sdf; write_default_sdf("models/gripper")"
    assert MODEL.read_text() == make_gripper_sdf(GripperParams())


def test_committed_sdf_parses_with_pd_shear_joints():
    plant = MultibodyPlant(0.003)
    Parser(plant).AddModels(str(MODEL))
    plant.Finalize()
    gains = {plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i)
             for i in plant.GetJointActuatorIndices()}
    assert set(gains) == {f"{s}_{j}_joint" for s in ("left", "right")
                          for j in ("finger", "shear_y", "shear_z", "twist")}
    gel = GelParams()
    assert gains["left_shear_y_joint"].get_controller_gains().p == pytest.approx(gel.shear_stiffness)
    assert gains["right_twist_joint"].get_controller_gains().p == pytest.approx(gel.k_theta())
    assert not gains["left_finger_joint"].has_controller()
    assert plant.num_constraints() == 1  # the finger mimic coupler


@pytest.mark.parametrize("field, value", [("thickness", -1.0), ("hydroelastic_modulus", 0.0),
                                          ("mu", float("nan")), ("marker_spacing", 0.01)])
def test_bad_gel_parameters_name_the_field(field, value):
    gel = GelParams(**{field: value})
    with pytest.raises(ValueError, match="gripper.gel"):
        make_gripper_sdf(GripperParams(gel=gel))


def test_slip_ratio_prediction():
    gel = GelParams()
    area = 0.015 * 0.024
    # μ·E·A/(H·k_s), worked by hand: 0.8·2e5·3.6e-4/(0.004·5000) = 2.88
    assert gel.slip_ratio(area) == pytest.approx(2.88)
