"""Sensor emulation of the simulated cell, one sensor per module.

Each sensor reads the scene's true geometry (PyBullet bodies, the true
contour) and adds its own seeded noise: ``ft_sensor`` (probe/contour contact
spring, friction, probe weight, bias), ``laser_distance`` (a ray to the
workpiece's front plane), ``laser_scanner`` (a horizontal fan of rays) and
``camera`` (rendered images).
"""
