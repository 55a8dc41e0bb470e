"""Regression: the model's removal curve on the held-out clots (never fitted) is pinned.

The held-out clots (config ``validation.heldout_seed``, ``heldout_trials``) at the pinned
frequencies, their lysis trials and the clot-dependent checks of each shipped model, against
its stored file in test/physics/data/: the default (experiment) model's 40-minute trials
(heldout_curve_experiment.json), the paper model's (config/rig_paper.yaml) and the pure
mechanisms' (config/rig_mechanisms.yaml) 8-s trials (heldout_curve.json,
heldout_curve_mechanisms.json). A change of the physics that moves a curve on purpose
regenerates its file with one command, ``python bench/heldout_curve.py [--config RIG_YAML]
--write`` (docs/model.md, "Validation"), and commits it with the change.
"""

import json
from pathlib import Path

import pytest

from clot_ros.physics.model import rubbing_film_drag_n_m_s
from clot_ros.physics.validation import heldout_curve_record

# the stored curve of each shipped model (bench/heldout_curve.py writes them)
STORED = {'experiment': Path(__file__).parent / 'data' / 'heldout_curve_experiment.json',
          'paper': Path(__file__).parent / 'data' / 'heldout_curve.json',
          'mechanisms': Path(__file__).parent / 'data' / 'heldout_curve_mechanisms.json'}
# Trial-mean removal rate within this of the stored curve (mm³/min): a fifth of the
# validation's removal tolerance (0.1). The trials are deterministic: any change of the
# physics or of the defaults that moves the curve by more is noticed.
CURVE_TOLERANCE_MM3_PER_MIN = 0.02
# The clot-dependent checks: removal and lysis rates within the curve's tolerance, the others
# (the field at the robot in T, the peak in Hz) within this fraction of the stored value.
CHECK_RELATIVE_TOLERANCE = 0.02


@pytest.fixture(scope='module', params=sorted(STORED))
def model(request):
    return request.param


@pytest.fixture(scope='module')
def config(model, config, paper_config, mechanisms_config):
    """Each model in turn: the default (experiment), the paper and the mechanisms overlays."""
    chosen = {'experiment': config, 'paper': paper_config,
              'mechanisms': mechanisms_config}[model]
    assert chosen.clot.contact_model == ('paper' if model == 'paper' else 'mechanisms')
    assert (rubbing_film_drag_n_m_s(chosen) > 0.0) == (model == 'experiment')  # the closure
    return chosen


@pytest.fixture(scope='module')
def stored(model):
    return json.loads(STORED[model].read_text())


@pytest.fixture(scope='module')
def record(config, stored):
    frequencies = [p['frequency_hz'] for p in stored['curve']]
    return heldout_curve_record(config, frequencies, duration_s=stored['duration_s'])


@pytest.mark.slow
def test_the_stored_curve_is_of_the_configured_heldout_clots(config, stored, record):
    # a moved held-out set or trial length needs a regenerated file, not a looser test
    for key in ('heldout_clots', 'duration_s', 'lysis_duration_s', 'integration'):
        assert record[key] == stored[key], key
    assert record['heldout_clots']['trials'] >= 24
    assert record['heldout_clots']['first_seed'] > config.validation.seed \
        + config.validation.trials - 1  # never the calibration clots


@pytest.mark.slow
def test_heldout_checks_that_passed_still_pass(stored, record):
    passing = [name for name, check in stored['checks'].items() if check['ok']]
    assert passing, 'the stored file should record which held-out checks pass'
    failed = [name for name in passing if not record['checks'][name]['ok']]
    assert not failed, f'held-out checks that passed now fail: {failed}'


@pytest.mark.slow
def test_heldout_curve_stays_within_tolerance_of_the_stored_curve(stored, record):
    now = {p['frequency_hz']: p['removal_rate_mm3_per_min'] for p in record['curve']}
    for point in stored['curve']:
        assert now[point['frequency_hz']] == pytest.approx(
            point['removal_rate_mm3_per_min'], abs=CURVE_TOLERANCE_MM3_PER_MIN), point
    for name, check in stored['checks'].items():
        tolerance = ({'abs': CURVE_TOLERANCE_MM3_PER_MIN} if name.endswith('_mm3_per_min')
                     else {'rel': CHECK_RELATIVE_TOLERANCE})
        assert record['checks'][name]['model'] == pytest.approx(check['model'], **tolerance), \
            name
