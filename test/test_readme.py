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


def test_readme_node_parameter_table_is_generated_from_the_specs():
    """The gate's and the node's own rows (velocity_input, odometry_heading, ...)."""
    from gyro_platform.config import GATE_PARAMETERS, NODE_OWN_PARAMETERS
    text = open(README, encoding='utf-8').read()
    block = re.search(r'<!-- NODE_PARAMETERS -->\n(.*?)\n<!-- /NODE_PARAMETERS -->', text, re.S)
    assert block, 'README lost its NODE_PARAMETERS markers'
    assert block.group(1) == markdown_table(GATE_PARAMETERS + NODE_OWN_PARAMETERS), \
        'README node parameter table is stale (see the command above it)'
    for name in ('velocity_input', 'odometry_heading', 'rejected_orientation'):
        assert f'`{name}`' in text
