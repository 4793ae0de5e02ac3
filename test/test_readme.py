"""The README's parameter table is the one generated from the parameter specs."""
import os
import re

from gyro_platform.core.parameters import markdown_table

README = os.path.join(os.path.dirname(__file__), '..', 'README.md')


def test_readme_parameter_table_is_generated_from_the_specs():
    text = open(README, encoding='utf-8').read()
    block = re.search(r'<!-- PARAMETERS -->\n(.*?)\n<!-- /PARAMETERS -->', text, re.S)
    assert block, 'README lost its PARAMETERS markers'
    assert block.group(1) == markdown_table(), \
        'README parameter table is stale: python -m gyro_platform.core.parameters'
    for command in ('make demo', 'make test'):
        assert command in text
