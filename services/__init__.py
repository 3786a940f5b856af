"""The processes of a deployment and the ``seiko`` command line, one subpackage per process.

Installed as ``seiko.services`` (the folder ``services/`` at the top of the repository)::

    cli          the ``seiko`` command: one subcommand per process or tool
    session      Zenoh sessions and per-key QoS, the same in every process
    summary      run summaries as valid JSON
    usage        a user's mistakes: one line and exit code 2 (``UsageError``), not a traceback
    router       ``seiko router``: the Zenoh hub of a multi-machine deployment
    robot/       ``seiko robot``: SEIKO at a fixed rate, its command inbox, lease and rejections
    operator/    ``seiko operator``: the Zenoh client and its inputs (scenario, keyboard, gamepad)
    adapter/     ``seiko adapter sim|can``: an adapter node for a simulated robot or CAN drives
    monitor/     ``seiko monitor``: the Rerun dashboard, its scene geometry apart from Rerun
    launch/      whole stacks on one machine: ``seiko demo``, ``seiko compare``
    tools/       ``seiko retarget`` (offline), ``seiko preset check`` and ``seiko bench``

Imports point down: ``cli`` imports the processes, the processes import ``session``,
``summary`` and ``usage``, and everything may import ``seiko`` (the algorithm) and ``seiko.adapters``.
"""
