"""
What a report is made of, a module per kind: numbers, text, plots.

:mod:`~gyro_platform.reporting.analysis` takes the numbers from a bag (tilt, periods, base
track, what the input gate did), :mod:`~gyro_platform.reporting.text` writes them as an
engineer reads them, :mod:`~gyro_platform.reporting.budget_tables` does the same for an error
budget, and :mod:`~gyro_platform.reporting.plots` draws the report's, the demo's, the sweep's
and the budget's figures with the helpers they share.  ``gyro-platform report`` puts them
together in :mod:`gyro_platform.bag_report`.
"""
