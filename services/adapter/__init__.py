"""``seiko adapter``: an adapter process for a simulated robot (``main``) or CAN drives
(``can_adapter``). The adapters themselves are the ``seiko.adapters`` package."""
