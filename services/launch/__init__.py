"""Whole stacks on one machine: starting and stopping ``seiko`` processes (``local_stack``),
``seiko demo`` (``demo``) and ``seiko compare`` (``compare``)."""
