"""Teleoperation: operator wrist pose + 21 hand keypoints -> FR3 + LEAP joint targets, tactile
readings -> vibration duties (paper section III).

Modules, one concept each: `frames` (poses, wxyz, tracker calibration), `arm` (relative
mapping, workspace clamp, IK with hold-last-valid), `hand_model` (LEAP kinematics on a
hand-only MuJoCo model), `keypoints` (MediaPipe keypoints -> hand frame, left/right),
`retargeting` (DexPilot with smooth schedules and the parallelism term), `haptics` (PWM
mapping + low-pass), `serial_link` (ESP32 protocol and sinks), `inputs` (replay, network and
synthetic sources), `fisheye` (hand-camera undistortion), `session` (the 20 Hz loop and its
recorder hook), `cli` (`vihateleop-teleop`). Envs never import this package; it drives them
through their public API only.
"""
