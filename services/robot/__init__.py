"""``seiko robot``: the robot-side service (``service``) and what sorts its input: the inbox
of operator and sensor keys (``inbox``), the operator lease (``lease``) and the rejection counts
(``rejections``); and what it tells its log, changes only (``watchers``)."""
