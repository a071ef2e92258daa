"""Simulated robot cell (PyBullet).

Two 6-DOF arms, workpiece, people, F/T sensor, laser distance sensor, laser scanner and
two cameras, as ROS 2 topics (docs/reference_task.md, the cell).
"""
