"""
The subcommands of ``gyro-platform``: each module is the thin face of one command.

The convention: ``commands/<command>.py`` holds ``add_parser(subparsers)``, which adds the
subcommand with its options and sets ``func`` to its ``run(args)``: the arguments, one call
into the module that does the work, what it returned printed, the exit status.  The work
lives in a module named for what it does, never for the command, so no two modules share a
name:

==========  ====================================================================
``info``    :mod:`gyro_platform.bag_info`
``bag``     :mod:`gyro_platform.bag.repair`
``import``  :mod:`gyro_platform.track_import`
``replay``  :mod:`gyro_platform.bag_replay`
``report``  :mod:`gyro_platform.bag_report` (:mod:`gyro_platform.reporting`)
``sweep``   :mod:`gyro_platform.campaign_sweep`, :mod:`gyro_platform.campaign_runner`
``budget``  :mod:`gyro_platform.core.error_budget`, :mod:`gyro_platform.reporting`
==========  ====================================================================

``sweep`` and ``budget`` name their base motion with the options of
:mod:`gyro_platform.motion_arguments`.  Errors the user can cause are raised as
``BagReadError``, ``BagExistsError``, ``BagWriteError``, ``ParameterError`` or ``OSError`` and
printed by :mod:`gyro_platform.cli` as one line.
"""
