"""
The subcommands of ``gyro-platform``, one module each.

Each module has ``add_parser(subparsers)``, which adds its subcommand with its options and
sets ``func`` to the function that runs it (returning the exit status).  Errors the user can
cause are raised as ``BagReadError``, ``BagExistsError``, ``BagWriteError``, ``ParameterError``
or ``OSError`` and printed by ``gyro_platform.cli`` as one line.
"""
