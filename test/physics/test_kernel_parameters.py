"""Layout of the kernel's parameter and auxiliary vectors: every slot named and filled once."""

import numpy as np
import pytest

from clot_ros.physics import kernels as kn
from clot_ros.physics import model

# slots beyond the first of the multi-slot blocks
PARAM_WIDTHS = {'P_QUAD_W0': 4}
AUX_WIDTHS = {'A_PREV_WALL_DELTA': kn.N_WALL_POINTS, 'A_CACHE_P0': 3, 'A_REMOVAL_INTEGRAL': 4,
              'A_FORCE_MAG': 3, 'A_TORQUE_MAG': 3, 'A_FORCE_CONTACT': 3, 'A_TORQUE_CONTACT': 3,
              'A_FIELD': 3, 'A_VELOCITY': 3, 'A_OMEGA': 3, 'A_ORBIT_INTEGRAL': 4,
              'A_STAGE_WEAR': 4}


def _coverage(prefix: str, size: int, widths: dict[str, int]) -> np.ndarray:
    count = np.zeros(size, dtype=int)
    for name, start in vars(kn).items():
        if name.startswith(prefix) and isinstance(start, int):
            count[start:start + widths.get(name, 1)] += 1
    return count


def test_index_constants_tile_the_vectors():
    assert np.all(_coverage('P_', kn.N_PARAMS, PARAM_WIDTHS) == 1)
    assert np.all(_coverage('A_', kn.N_AUX, AUX_WIDTHS) == 1)
    loads = sorted(v for n, v in vars(kn).items() if n.startswith('LOAD_'))
    assert loads == list(range(kn.N_LOADS))


@pytest.mark.parametrize('clot_enabled', [True, False])
@pytest.mark.parametrize('configuration', ['config', 'mechanisms_config'])
def test_every_parameter_slot_is_filled_exactly_once(request, configuration, clot_enabled):
    config = request.getfixturevalue(configuration)  # both clot-contact models
    values = model.kernel_parameter_values(config, model.ClotSample(1.2, 0.8, 1.1, 0.9, 3,
                                                                    1.05, 0.95),
                                           0.03, clot_enabled)
    count = np.zeros(kn.N_PARAMS, dtype=int)
    for name, value in values.items():
        start = getattr(kn, f'P_{name.upper()}')
        count[start:start + np.size(value)] += 1
    assert np.all(count == 1)
    params = model.kernel_parameters(config, clot_enabled=clot_enabled)
    assert params.shape == (kn.N_PARAMS,)
    assert np.all(np.isfinite(params))
    assert params[kn.P_CLOT_ENABLED] == (1.0 if clot_enabled else 0.0)
    mechanisms = config.clot.contact_model == 'mechanisms'
    assert params[kn.P_CONTACT_MODEL] == (kn.CONTACT_MECHANISMS if mechanisms
                                          else kn.CONTACT_PAPER)


def test_parameter_vector_rejects_missing_doubled_and_unknown_slots(config):
    values = model.kernel_parameter_values(config)
    missing = {k: v for k, v in values.items() if k != 'mass'}
    with pytest.raises(ValueError, match=r'P_MASS \(0x\)'):
        model.parameter_vector(missing)
    overlapping = dict(values, kappa=np.zeros(2))  # runs into P_QUAD_W0
    with pytest.raises(ValueError, match=r'P_QUAD_W0 \(2x\)'):
        model.parameter_vector(overlapping)
    with pytest.raises(ValueError, match='P_NO_SUCH'):
        model.parameter_vector(dict(values, no_such=1.0))
    assert model.parameter_slot_name(kn.P_QUAD_W0 + 2) == 'P_QUAD_W0+2'
