"""``seiko monitor``: the process feeding Rerun from Zenoh (``monitor``), the dashboard's Rerun
logging (``dashboard``) and the geometry it draws, computed without Rerun (``scene``)."""
