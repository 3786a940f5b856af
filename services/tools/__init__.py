"""Tools that are not processes of a deployment: ``seiko retarget`` (a scenario offline),
``seiko preset check`` (a preset's robot and what looks wrong in it) and ``seiko bench`` (step
timings; ``--e2e`` over a local stack)."""
