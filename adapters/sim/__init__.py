"""Simulated robots: ``kinematic`` (ideal tracking) and ``mujoco`` (physics)."""
