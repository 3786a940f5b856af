"""``seiko operator``: the operator's Zenoh client (``client``), its inputs (``scenario_input``,
``keyboard``, ``gamepad``) and the process entry (``main``). Inputs import the client; the entry
imports the inputs; nothing imports the entry."""
