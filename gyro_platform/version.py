"""The installed distribution's version, for ``--version`` and a campaign's manifest."""
from importlib.metadata import PackageNotFoundError, version
import os
import re


def package_version() -> str:
    """Return the installed distribution's version (setup.py takes it from package.xml)."""
    try:
        return version('gyro_platform')
    except PackageNotFoundError:        # a source tree on sys.path: its package.xml
        path = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'package.xml')
        try:
            with open(path, encoding='utf-8') as f:
                return re.search(r'<version>([^<]+)</version>', f.read()).group(1).strip()
        except (OSError, AttributeError):
            return '0+unknown'


__version__ = package_version()
