"""Mock PR2 for compliant_pivot: honest quasi-static physics (physics.py), its
parameters and F/T noise profiles (params.py), rotations (rotations.py), and
its configuration loader (config.py).  The rclpy node is scripts/mock_pr2_node.py.

Nothing here imports rclpy: the physics runs and is tested with plain numpy.
"""

from .params import PhysicsParams, noise_profiles  # noqa: F401
from .physics import MockPR2Physics, TrueState, spring_torque  # noqa: F401
