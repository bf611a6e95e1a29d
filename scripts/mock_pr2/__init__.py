"""Mock PR2 for compliant_pivot: honest quasi-static physics (physics.py) and
its configuration loader (config.py).  The rclpy node is scripts/mock_pr2_node.py.

Nothing here imports rclpy: the physics runs and is tested with plain numpy.
"""

from .physics import MockPR2Physics, PhysicsParams, TrueState, noise_profiles, spring_torque  # noqa: F401
