import numpy as np
import pytest

import rodsde as rs


def test_axes_are_a_product_in_c_order():
    grid = rs.Grid(axes={"omega_ratio": [0.9, 1.1], "alpha": [0.1, 1.5, 2.9]}, fixed={"bonds": 6})
    assert grid.dims == ("omega_ratio", "alpha")
    assert grid.shape == (2, 3) and grid.size == 6
    assert list(grid.indices()) == [(i, j) for i in range(2) for j in range(3)]
    assert grid.labels((1, 2)) == {"omega_ratio": 1.1, "alpha": 2.9}
    assert grid.point((1, 2)) == rs.RunParameters(bonds=6, omega_ratio=1.1, alpha=2.9)
    assert grid.coords() == {
        "omega_ratio": ("omega_ratio", [0.9, 1.1]),
        "alpha": ("alpha", [0.1, 1.5, 2.9]),
    }


def test_a_table_is_one_dimension_after_the_axes():
    grid = rs.Grid(
        axes={"omega_ratio": [0.9, 1.0, 1.1]},
        points={"persistence": [100, 1000], "seed": [3, 4]},
        fixed={"temperature": 1.0},
    )
    assert grid.dims == ("omega_ratio", "point") and grid.shape == (3, 2) and grid.size == 6
    assert grid.labels((2, 1)) == {"omega_ratio": 1.1, "persistence": 1000.0, "seed": 4}
    point = grid.point((2, 1))
    assert (point.persistence, point.seed, point.temperature) == (1000.0, 4, 1.0)
    assert grid.coords()["seed"] == ("point", [3, 4])
    table = rs.Grid(points={"seed": [0, 1, 2]})
    assert table.dims == ("point",) and table.shape == (3,)
    empty = rs.Grid()
    assert empty.dims == () and empty.shape == () and list(empty.indices()) == [()]
    assert empty.point(()) == rs.RunParameters()


def test_values_take_the_parameters_types():
    # 100 and 100.0 make one grid (and one spec hash); NumPy values become Python ones.
    grid = rs.Grid(axes={"persistence": [np.int64(100), 1000]}, fixed={"bonds": 6.0})
    assert grid.axes == {"persistence": (100.0, 1000.0)} and grid.fixed == {"bonds": 6}
    assert type(grid.axes["persistence"][0]) is float and type(grid.fixed["bonds"]) is int
    assert grid == rs.Grid(axes={"persistence": [100.0, 1000.0]}, fixed={"bonds": 6})
    assert rs.Grid(**grid.as_dict()) == grid


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(axes={"omgea_ratio": [1.0]}), "unknown parameter 'omgea_ratio'; known: bonds"),
        (dict(axes={"alpha": []}), "axis alpha is empty; give it at least one value"),
        (dict(axes={"shape": "arc"}), "axis shape must be a list of values, got 'arc'"),
        (dict(axes={"alpha": [0.1, 0.1]}), r"axis alpha repeats a value: \[0.1, 0.1\]"),
        (dict(axes={"alpha": [0.1, 4.0]}), r"alpha must be in \[-pi, pi\] \(rad\), got 4.0"),
        (dict(points={"seed": []}), "points seed is empty"),
        (
            dict(points={"seed": [0, 1], "alpha": [0.1]}),
            "points: every column must have the same length, got {'seed': 2, 'alpha': 1}",
        ),
        (
            dict(axes={"alpha": [0.1]}, fixed={"alpha": 0.2}),
            r"parameter alpha is given more than once \(axes, points, fixed\)",
        ),
        (dict(fixed={"bonds": 1}), "bonds must be an integer >= 2, got 1"),
        (dict(fixed={"colour": "red"}), "unknown parameter 'colour'"),
    ],
)
def test_bad_grids_are_refused_with_one_line(kwargs, message):
    with pytest.raises(ValueError, match=message) as err:
        rs.Grid(**kwargs)
    assert "\n" not in str(err.value)
