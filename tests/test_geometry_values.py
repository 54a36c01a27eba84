"""campaign.geometry: the signed distance inside a polygon (the campaign's depth figures).

``test_campaign`` compares :func:`polygon_signed_distance` with the obstacle's own signed
distance at points outside; here points inside and on the boundary of a square and of a
triangle, against their distances to the edges worked out by hand.
"""

import numpy as np

from drake_dmp.campaign.geometry import polygon_signed_distance

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])  # counter-clockwise


def test_inside_a_square_is_minus_the_distance_to_the_nearest_edge():
    points = np.array([[1.0, 1.0], [0.5, 1.0], [1.5, 0.2], [1.9, 1.9], [1.0, 0.0], [2.0, 2.0]])
    np.testing.assert_allclose(
        polygon_signed_distance(SQUARE, points), [-1.0, -0.5, -0.2, -0.1, 0.0, 0.0], atol=1e-15
    )


def test_outside_a_square_is_the_distance_to_the_polygon():
    points = np.array([[3.0, 1.0], [-1.0, -1.0], [1.0, 2.5], [3.0, 3.0]])
    np.testing.assert_allclose(
        polygon_signed_distance(SQUARE, points), [1.0, np.sqrt(2), 0.5, np.sqrt(2)], atol=1e-15
    )


def test_inside_a_triangle():
    """Right triangle (0, 0), (3, 0), (0, 4): the incircle centre (1, 1) is 1 from each edge."""
    tri = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])
    points = np.array([[1.0, 1.0], [0.5, 2.0], [2.9, 0.05]])
    # (0.5, 2): 0.5 from x = 0; the hypotenuse 4x + 3y = 12 is |2 + 6 - 12| / 5 = 0.8 away
    # (2.9, 0.05): 0.05 from y = 0; the hypotenuse |11.6 + 0.15 - 12| / 5 = 0.05 away
    np.testing.assert_allclose(
        polygon_signed_distance(tri, points), [-1.0, -0.5, -0.05], atol=1e-12
    )


def test_points_inside_and_outside_in_one_call():
    """Each point's own side: one outside point does not flip the inside ones."""
    points = np.array([[1.0, 1.0], [3.0, 1.0], [0.5, 1.0], [-1.0, -1.0]])
    np.testing.assert_allclose(
        polygon_signed_distance(SQUARE, points), [-1.0, 1.0, -0.5, np.sqrt(2)], atol=1e-15
    )
