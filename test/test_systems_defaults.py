"""Every system runs with its config file, and with only its name (or says what to add)."""
import glob
import os

from gyro_platform import ParameterError, simulate
from gyro_platform.core.parameters import SYSTEMS
from gyro_platform.core.scenarios import make_scenario, sample_scenario
from gyro_platform.node_parameters import core_params, load_params_file
import numpy as np
import pytest

CONFIG = os.path.join(os.path.dirname(__file__), '..', 'config')
R = 6_371_000.0


@pytest.fixture(scope='module')
def ship():
    """Two minutes of the ship scenario at 45° N, 10 Hz."""
    return sample_scenario(make_scenario('ship', initial_latitude=45.0),
                           np.arange(0.0, 120.0, 0.1))


@pytest.mark.parametrize('system', SYSTEMS)
def test_config_file_starts_tilted_at_mid_latitude_and_moves(system, ship):
    values = core_params(load_params_file(os.path.join(CONFIG, f'{system}.yaml')))
    assert values['system'] == system
    assert 30.0 <= values['initial_latitude'] <= 60.0
    tilt0 = np.linalg.norm(values['initial_error'][:2])
    assert tilt0 > 0.0
    result = simulate(values, ship['t'], ship['velocity'], ship['acceleration'])
    assert result.tilt[0] == pytest.approx(tilt0, rel=1e-9)
    # something happens: the tilt changes by more than round-off within two minutes
    assert np.ptp(result.tilt) > 1e-3 * tilt0


def test_every_system_has_a_config_file():
    names = sorted(os.path.basename(p)[:-5] for p in glob.glob(os.path.join(CONFIG, '*.yaml')))
    assert names == sorted(SYSTEMS)


@pytest.mark.parametrize('system', [s for s in SYSTEMS if s != 'lagrange_top'])
def test_name_alone_runs(system, ship):
    result = simulate({'system': system}, ship['t'], ship['velocity'], ship['acceleration'])
    assert np.all(np.isfinite(result.orientation))
    assert result.tilt.max() < 1e-9          # starts on its ideal motion and stays there


@pytest.mark.parametrize('system', ['physical_pendulum', 'general'])
def test_inertia_zero_is_the_schuler_tuning(system, ship):
    """equatorial_inertia 0 means I1 = lm R: the same motion as the Schuler pendulum."""
    params = {'initial_error': [1e-3, 0.0, 0.0], 'initial_latitude': 45.0}
    tuned = simulate({**params, 'system': 'schuler_pendulum'}, ship['t'], ship['velocity'],
                     ship['acceleration'])
    other = simulate({**params, 'system': system}, ship['t'], ship['velocity'],
                     ship['acceleration'])
    explicit = simulate({**params, 'system': system, 'equatorial_inertia': R,
                         'polar_inertia': R}, ship['t'], ship['velocity'], ship['acceleration'])
    np.testing.assert_allclose(other.error_angles, tuned.error_angles, atol=1e-12)
    np.testing.assert_array_equal(other.error_angles, explicit.error_angles)


def test_gyroframe_polar_inertia_zero_is_equatorial(ship):
    """polar_inertia 0 means I3 = I1 = lm R (a = 0), as for the Schuler pendulum."""
    args = (ship['t'], ship['velocity'], ship['acceleration'])
    params = {'system': 'gyroframe', 'spin_rate': 0.5, 'initial_error': [1e-3, 0.0, 0.0]}
    default = simulate(params, *args)
    explicit = simulate({**params, 'polar_inertia': R}, *args)
    np.testing.assert_array_equal(default.error_angles, explicit.error_angles)


def test_lagrange_top_says_what_to_add(ship):
    with pytest.raises(ParameterError) as info:
        simulate({'system': 'lagrange_top'}, ship['t'], ship['velocity'], ship['acceleration'])
    message = str(info.value)
    assert info.value.name == 'equatorial_inertia'
    assert 'add e.g. equatorial_inertia: 0.1' in message and 'config/lagrange_top.yaml' in message
    assert '\n' not in message
    top = simulate({'system': 'lagrange_top', 'equatorial_inertia': 0.1,
                    'initial_error': [0.1, 0.0, 0.0], 'max_step': 0.001},
                   ship['t'][:200], ship['velocity'][:200], ship['acceleration'][:200])
    assert np.ptp(top.tilt) > 1e-3          # polar_inertia 0 = I1: a hanging pendulum swings


@pytest.mark.parametrize('system', SYSTEMS)
def test_config_file_predicts_its_period(system):
    """
    The period ``report`` predicts from each config file: 2π√(I1/(lm g)) in closed form.

    The physical pendulum's own (I1 = 0.2 kg m², lm = 1 kg m: 0.897 s), the Schuler period
    2π√(R/g) for every Schuler-tuned system, none for the top (and it says why).
    """
    import math
    from gyro_platform.reporting.analysis import predicted_period
    values = core_params(load_params_file(os.path.join(CONFIG, f'{system}.yaml')))
    period, why = predicted_period(values)
    g = values['gravity']
    if system == 'lagrange_top':
        assert period is None and 'no pendulum period' in why
    elif system == 'physical_pendulum':
        assert period == pytest.approx(2 * math.pi * math.sqrt(0.2 / (1.0 * g)), rel=1e-14)
    else:
        assert why == ''
        assert period == pytest.approx(2 * math.pi * math.sqrt(values['earth_radius'] / g),
                                       rel=1e-12)
