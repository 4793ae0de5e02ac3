"""
``gyro-platform report``: summary table and PNG plots of a replayed or recorded bag.

The numbers come from :mod:`gyro_platform.reporting.analysis` (tilt, periods, base track, what
the input gate did), their text from :mod:`gyro_platform.reporting.text` (angles in arcsec,
arcmin or deg by their size, round-off shown as 0, the Schuler period 2π√(R/g) beside the
measured one) and the plots from :mod:`gyro_platform.reporting.plots` (headless, Agg):
the tilt components, the error angles and the base track, in east/north metres (or km beyond
5 km) from the start, equal aspect.  An earlier report is never overwritten.
"""
from __future__ import annotations

import os

from gyro_platform.output_paths import fresh_path
from gyro_platform.reporting.analysis import analyse, Series
from gyro_platform.reporting.plots import report_plots
from gyro_platform.reporting.text import Report


def default_output(bag: str) -> str:
    """``bags/<bag name>_report`` under the working directory (before :func:`fresh_path`)."""
    name = os.path.basename(os.fspath(bag).rstrip(os.sep)) or 'bag'
    if name.endswith('.mcap'):
        name = name[:-len('.mcap')]
    return os.path.join('bags', f'{name}_report')


def report(bag: str, out_dir: str | None = None, *, orientation_topic: str = '/platform/tilt',
           fix_topic: str = '/base/fix', velocity_topic: str = '/base/velocity') -> Report:
    """
    Compute the summary of ``bag`` and write the PNG plots into a new folder.

    The folder is ``out_dir``, default ``bags/<bag name>_report``; when it is taken (and not
    an empty folder) ``_1``, ``_2``... is appended: an earlier report is never overwritten.
    ``orientation_topic`` is the Vector3Stamped error-angle topic (``/platform/tilt``).

    Raises
    ------
    BagReadError
        If the bag cannot be read or has no message on ``orientation_topic``.

    """
    result, series = analyse(bag, orientation_topic=orientation_topic, fix_topic=fix_topic,
                             velocity_topic=velocity_topic)
    return write_plots(result, series, out_dir if out_dir is not None else default_output(bag))


def write_plots(result: Report, series: Series, out_dir: str) -> Report:
    """Write the plots of an :func:`analyse` result into ``fresh_path(out_dir)``; the result."""
    result.out_dir = fresh_path(out_dir)
    result.plots = report_plots(result.out_dir, result, series)
    return result
