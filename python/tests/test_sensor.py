"""The Python UAV's sensor against the definitions (the Rust UAV's trace is
checked end to end in tests/e2e/python.rs)."""

import unittest

from ap_uav.sensor import GridSensor, Observation, inverse_cdf, view


class InverseCdf(unittest.TestCase):
    def test_skips_zeros_and_falls_back_to_the_last_positive(self):
        # The cases of shared::rng's own test.
        p = [0.0, 0.25, 0.0, 0.5, 0.2499, 0.0]
        self.assertEqual(inverse_cdf(p, 0.0), 1)
        self.assertEqual(inverse_cdf(p, 0.2499), 1)
        self.assertEqual(inverse_cdf(p, 0.25), 3)
        self.assertEqual(inverse_cdf(p, 0.7499), 3)
        self.assertEqual(inverse_cdf(p, 0.75), 4)
        self.assertEqual(inverse_cdf(p, 0.99995), 4)


class View(unittest.TestCase):
    def test_a_view_is_fov_squared_cells_inside_the_map(self):
        for w, h in [(8, 8), (5, 3), (3, 3)]:
            for center in range(w * h):
                cells = view(w, h, center, 3)
                self.assertEqual(len(cells), 9)
                self.assertIn(center, cells)
                self.assertTrue(all(0 <= c < w * h for c in cells))

    def test_a_view_wider_than_the_map_is_the_map(self):
        self.assertEqual(sorted(view(2, 1, 0, 3)), [0, 1])


class Likelihood(unittest.TestCase):
    def test_every_column_sums_to_one(self):
        for (w, h), sensor in [
            ((8, 8), GridSensor()),
            ((1, 1), GridSensor(1, 0.9, 0.0)),
            ((3, 1), GridSensor(3, 0.6, 0.3)),
            ((5, 5), GridSensor(5, 0.5, 0.5)),
        ]:
            for position in range(w * h):
                for s in range(w * h):
                    row = sensor.likelihood(w, h, position, s)
                    self.assertEqual(len(row), w * h)
                    self.assertAlmostEqual(sum(row), 1.0, places=12)
                    self.assertTrue(all(p >= 0.0 for p in row))

    def test_the_paper_sensor_by_its_definition(self):
        g = GridSensor(3, 0.75, 0.2)
        # UAV over cell 9 of the 8 x 8 map: it sees cells 0-2, 8-10, 16-18.
        row = g.likelihood(8, 8, 9, 10)
        self.assertEqual(row[10], 0.75)
        self.assertEqual(row[0], 0.2 / 8)
        self.assertAlmostEqual(row[63], (1 - 0.75 - 0.2) / 55, places=15)
        # The robot out of view: uniform.
        self.assertEqual(set(g.likelihood(8, 8, 9, 63)), {1 / 64})

    def test_a_reading_is_the_inverse_cdf_of_the_draw(self):
        g = GridSensor()
        obs = dict(episode=0, step=0, position=9, width=8, height=8)
        self.assertEqual(g(Observation(true_cell=10, draw=0.0, **obs)), 0)
        # Past the in-view others before it, the true cell's own mass.
        before = sum(g.likelihood(8, 8, 9, 10)[:10])
        self.assertEqual(g(Observation(true_cell=10, draw=before, **obs)), 10)
        self.assertEqual(g(Observation(true_cell=10, draw=before + 0.7499, **obs)), 10)


if __name__ == "__main__":
    unittest.main()
