"""The human body: skeleton, forward kinematics, proportions, joint angles, rig rotations, volumes."""
