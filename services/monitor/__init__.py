"""``seiko monitor``: the process feeding Rerun from Zenoh (``monitor``) and the dashboard it
draws (``dashboard``)."""
