"""MuJoCo (sim_bridge) and Pinocchio (executor) agree on the Panda's hand and TCP poses."""
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from disco_core.robot_description import panda_description
from sim_bridge.build import panda_spec


def test_mujoco_and_pinocchio_hand_and_tcp_poses_agree_to_0p1_mm():
    desc = panda_description()
    m = panda_spec().compile()
    d = mujoco.MjData(m)
    pm = pin.buildModelFromUrdf(desc.urdf)
    pd = pm.createData()
    rng = np.random.default_rng(0)
    qadr = [m.jnt_qposadr[m.joint(j).id] for j in desc.arm_joints + desc.finger_joints]
    lo = np.array([m.jnt_range[m.joint(j).id][0] for j in desc.arm_joints + desc.finger_joints])
    hi = np.array([m.jnt_range[m.joint(j).id][1] for j in desc.arm_joints + desc.finger_joints])
    assert np.allclose(lo[:7], pm.lowerPositionLimit[:7]) and np.allclose(hi[:7], pm.upperPositionLimit[:7])
    worst = 0.0
    for _ in range(100):
        q = rng.uniform(lo, hi)
        d.qpos[qadr] = q
        mujoco.mj_kinematics(m, d)
        pin.framesForwardKinematics(pm, pd, q)
        for frame in (desc.flange_frame, desc.hand_frame, desc.tcp_frame, *desc.finger_links):
            b = m.body(frame).id
            oMf = pd.oMf[pm.getFrameId(frame)]
            worst = max(worst, np.linalg.norm(d.xpos[b] - oMf.translation))
            np.testing.assert_allclose(d.xmat[b].reshape(3, 3), oMf.rotation, atol=1e-6)
    assert worst < 1e-4, worst
    # TCP is 0.1034 m along the hand z
    T_hand, T_tcp = d.xmat[m.body(desc.hand_frame).id].reshape(3, 3), d.xpos[m.body(desc.tcp_frame).id]
    np.testing.assert_allclose(T_tcp - d.xpos[m.body(desc.hand_frame).id], desc.tcp_offset * T_hand[:, 2], atol=1e-9)


def test_joint_limits_come_from_the_urdf_pinocchio_and_mujoco_load():
    desc = panda_description()
    lim = desc.joint_limits()
    pm = pin.buildModelFromUrdf(desc.urdf)
    np.testing.assert_array_equal(lim.lower, pm.lowerPositionLimit[:7])
    np.testing.assert_array_equal(lim.upper, pm.upperPositionLimit[:7])
    np.testing.assert_array_equal(lim.velocity, pm.velocityLimit[:7])
    np.testing.assert_array_equal(lim.effort, pm.effortLimit[:7])
    m = panda_spec().compile()
    for i, j in enumerate(desc.arm_joints):  # the sim's torque limits are the URDF efforts
        a = m.actuator(f"{j}_pos").id
        np.testing.assert_array_equal(m.actuator_forcerange[a], [-lim.effort[i], lim.effort[i]])
    assert desc.joint_limits(desc.finger_joints).upper.tolist() == [desc.max_width / 2] * 2
    with pytest.raises(KeyError, match="panda_joint9"):
        desc.joint_limits(("panda_joint9",))
