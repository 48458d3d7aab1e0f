import numpy as np
import pytest

from resim.fluids.tables import lookup, table_lookup, uniform_table


def test_uniform_table_and_its_kernel_lookup_agree_with_np_interp():
    table = uniform_table(lambda s: s**3, 0.1, 0.9, points=33)
    saturations = np.linspace(0.0, 1.0, 301)
    expected = np.interp(saturations, *table)
    kernel = np.array([table_lookup(s, *table) for s in saturations])
    np.testing.assert_allclose(kernel, expected, rtol=0, atol=1e-15)
    assert np.array_equal(lookup(table, saturations), expected)
    assert kernel[0] == table[1][0] and kernel[-1] == table[1][-1]   # held beyond the ends


@pytest.mark.parametrize("low, high, points, message", [
    (0.5, 0.5, 11, "lowest < highest"), (0.0, 1.0, 1, "points must be an integer >= 2")])
def test_bad_tables_are_refused(low, high, points, message):
    with pytest.raises(ValueError, match=message):
        uniform_table(np.zeros_like, low, high, points)
