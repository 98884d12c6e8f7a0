"""validation.beam.headline: the series of the accuracy tables and the wall time to 1 %, on made-up rows whose errors
fall as a power of the wall time, so that the log-log interpolation is exact."""

import math

from validation.beam.headline import label, series, wall_to


def _row(variant, res, wall, error, fem, clamp="ghosts", integrator="leapfrog"):
    return {"variant": variant, "clamp": clamp, "integrator": integrator, "resolution": res, "wall_time_s": wall,
            "period_s": fem * (1.0 + error), "status": "ok"}


def test_wall_to_one_percent_is_interpolated_log_log():
    fem = 7.3e-3
    # error = 0.04 (w / 1 s)^-1: 1 % at w = 4 s exactly
    rows = [_row("delta", r, w, 0.04 / w, fem, "particles", "midpoint") for r, w in ((10, 1.0), (20, 2.0), (40, 8.0))]
    rows.append({**rows[0], "status": "failed: blew up"})  # unfinished rows are left out
    groups = series(rows, fem)
    (key, pts), = groups.items()
    assert key == ("delta", "particles", "midpoint") and [p[0] for p in pts] == [10, 20, 40]
    assert math.isclose(pts[1][2], 0.02, rel_tol=1e-12)
    assert wall_to(pts) == "4.0 s"
    assert wall_to(pts[:2]) == "> 2.0 s" and wall_to(pts[2:]) == "< 8.0 s"
    assert label(key) == "delta, paper, midpoint"
    assert label(("delta:quadratic,consistent", "ghosts", "leapfrog")) == "delta, accurate, leapfrog"
