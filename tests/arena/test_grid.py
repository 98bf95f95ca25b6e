"""Large arenas through the grid (docs/design.md "Arena", docs/spec.md §4.6, §4.9):
the same views as the full sweep and the brute-force reference, the same bits
for proximity, collisions, stations and encounters as the loops over everything."""

from __future__ import annotations

import math

import numpy as np
import pytest

import swarmevo.arena.batch as batch_module
from swarmevo.arena.batch import ArenaBatch
from swarmevo.arena.config import ArenaConfig
from swarmevo.arena.grid import box_grid, build_disc_grid, grid_shape
from swarmevo.arena.layout import box_arrays
from swarmevo.arena.proximity import _proximity_core, _proximity_grid_core, proximity_dirs
from swarmevo.arena.vision import vision_bins, vision_scratch_size
from swarmevo.arena.vision_grid import vision_grid_bins, vision_grid_scratch_size
from tests.arena.reference import ref_pixels, ref_proximity

FOV = math.radians(72.0)
WALL = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _arena_scene(n_robots: int, seed: int = 0) -> dict:
    """The disc list (stations, then robots) and boxes of a freshly placed arena of
    ``scale_to_robots = n_robots``, with random colours (so every object differs)."""
    config = ArenaConfig(scale_to_robots=n_robots)
    b = ArenaBatch(config, [seed])
    stations = b.array("stations")[0]
    pose = b.array("pose")[0]
    discs = np.zeros((len(stations) + len(pose), 3))
    discs[:len(stations), :2] = stations
    discs[:len(stations), 2] = config.station_radius
    discs[len(stations):, :2] = pose[:, :2]
    discs[len(stations):, 2] = config.robot_radius
    boxes, _ = box_arrays(config)
    rng = np.random.default_rng(seed + 100)
    scene = {"width": config.width, "height": config.height, "stripe_len": 0.25,
             "wall_col": WALL, "boxes": boxes, "box_col": rng.random((len(boxes), 3)),
             "discs": discs, "disc_col": rng.random((len(discs), 3))}
    h, nx, ny = grid_shape(config.width, config.height, len(discs), 0.05, 0.13)
    cell_start = np.zeros(nx * ny + 1, np.int64)
    cell_item = np.zeros(len(discs), np.int64)
    build_disc_grid(discs, h, nx, ny, cell_start, cell_item)
    box_start, box_item = box_grid(boxes, h, nx, ny)
    scene["grid"] = (h, nx, ny, 0.05, cell_start, cell_item, box_start, box_item)
    scene["robots"] = np.arange(len(stations), len(discs))
    scene["headings"] = pose[:, 2]
    return scene


def _args(s):
    return (s["width"], s["height"], s["stripe_len"], s["wall_col"], s["boxes"], s["box_col"],
            s["discs"], s["disc_col"])


def _views(s, n_bins, rows):
    full = np.zeros((len(rows), 3 * n_bins))
    grid = np.zeros((len(rows), 3 * n_bins))
    sf = np.zeros(vision_scratch_size(len(s["discs"]), len(s["boxes"])))
    sg = np.zeros(vision_grid_scratch_size(len(s["discs"]), len(s["boxes"])))
    for k, i in enumerate(rows):
        x, y, _ = s["discs"][i]
        h = s["headings"][i - s["robots"][0]]
        vision_bins(x, y, h, i, *_args(s), FOV, n_bins, full[k], sf)
        vision_grid_bins(x, y, h, i, *_args(s), FOV, n_bins, grid[k], sg, *s["grid"])
    return full, grid


def test_grid_shape_holds_the_arena_and_the_largest_query():
    h, nx, ny = grid_shape(32.0, 8.0, 3584, 0.05, 0.3)
    assert nx * h >= 32.0 and ny * h >= 8.0 and h >= 0.3
    assert grid_shape(2.0, 2.0, 0, 0.05, 0.1)[1:] == (1, 1)


def test_disc_grid_lists_every_disc_once_in_its_cell():
    rng = np.random.default_rng(0)
    discs = np.column_stack([rng.uniform(0, 5, 300), rng.uniform(0, 3, 300), np.full(300, .03)])
    discs[0, :2] = (5.0, 3.0)  # on the far edges
    h, nx, ny = grid_shape(5.0, 3.0, 300, 0.03, 0.1)
    start = np.zeros(nx * ny + 1, np.int64)
    item = np.zeros(300, np.int64)
    build_disc_grid(discs, h, nx, ny, start, item)
    assert sorted(item.tolist()) == list(range(300))
    for c in range(nx * ny):
        rows = item[start[c]:start[c + 1]]
        assert list(rows) == sorted(rows)
        for r in rows:
            i = min(int(discs[r, 0] / h), nx - 1)
            j = min(int(discs[r, 1] / h), ny - 1)
            assert i + nx * j == c


@pytest.mark.parametrize("n_robots", [4, 64, 1024])
def test_grid_views_are_the_full_sweeps_views(n_robots):
    """Every robot's view (up to 300) through the grid and through the full sweep of
    every object: the same colour in every direction, so equal up to rounding."""
    s = _arena_scene(n_robots)
    rows = s["robots"][:300]
    for n_bins in (3, 9):
        full, grid = _views(s, n_bins, rows)
        assert np.abs(full - grid).max() < 1e-12


@pytest.mark.parametrize("n_robots", [4, 64, 1024])
def test_grid_views_match_the_brute_force_reference(n_robots):
    s = _arena_scene(n_robots, seed=3)
    rows = s["robots"][:6]
    _, grid = _views(s, 9, rows)
    scene = {k: s[k] for k in ("width", "height", "stripe_len", "wall_col", "boxes", "box_col",
                               "discs", "disc_col")}
    worst = 0.0
    for k, i in enumerate(rows):
        x, y, _ = s["discs"][i]
        ref = ref_pixels(scene, x, y, s["headings"][i - s["robots"][0]], i, rays=400)
        worst = max(worst, float(np.abs(grid[k] - ref.reshape(-1)).max()))
    # docs/spec.md §4.6 allows 0.02; 400 rays per pixel sample to about 5e-3
    assert worst < 8e-3, worst


def test_grid_proximity_is_the_full_loops_bits():
    s = _arena_scene(256, seed=1)
    h, nx, ny, r_max, cs, ci, bs, bi = s["grid"]
    dirs = proximity_dirs(np.radians([24.0, 0.0, -24.0]))
    worst = 0.0
    for i in s["robots"]:
        x, y, _ = s["discs"][i]
        hd = s["headings"][i - s["robots"][0]]
        a = np.zeros(3)
        b = np.zeros(3)
        args = (x, y, math.cos(hd), math.sin(hd), 0.03, i, s["width"], s["height"], s["boxes"],
                s["discs"], dirs, 0.1)
        _proximity_core(*args, a, 0)
        _proximity_grid_core(*args, b, 0, h, nx, ny, r_max, cs, ci, bs, bi)
        assert a.tobytes() == b.tobytes()
        ref = ref_proximity(s, x, y, hd, 0.03, i)
        worst = max(worst, float(np.abs(a - ref).max()))
    assert worst < 1e-9


def _run_both(monkeypatch, config, ticks, seed=0, networks=False):
    """The same arena stepped with the grid and with the loops over everything."""
    out = []
    for grid in (True, False):
        monkeypatch.setattr(batch_module, "GRID_MIN_OBJECTS", 0 if grid else 10**9)
        b = ArenaBatch(config, [seed, seed + 1])
        assert b._grid is grid
        rng = np.random.default_rng(seed)
        enc = []
        if networks:
            from swarmevo.genome import Genome
            g = np.random.default_rng(seed + 7)
            b.set_genomes([[Genome.random(g, "H", hidden=5) for _ in range(b.n_robots)]
                           for _ in range(2)])
            e = b.run(ticks)
            enc.append((e.arena.tolist(), e.tick.tolist(), e.robot_a.tolist(),
                        e.robot_b.tolist()))
        else:
            for _ in range(ticks):
                # mostly forward, so that robots meet, crowd stations and walls
                act = np.clip(rng.normal(0.6, 0.6, (2, b.n_robots, 2)), -1, 1)
                e = b.step_actions(act)
                enc.append((e.arena.tolist(), e.tick.tolist(), e.robot_a.tolist(),
                            e.robot_b.tolist()))
        out.append((b.state_dict()["state"], enc))
    return out


@pytest.mark.parametrize("single_station", [True, False])
def test_grid_motion_stations_encounters_are_the_full_loops_bits(monkeypatch, single_station):
    config = ArenaConfig(scale_to_robots=64, migration_grace=20, single_station=single_station,
                         charge_ticks=3, recharge_ticks=7)
    (st_g, enc_g), (st_f, enc_f) = _run_both(monkeypatch, config, 300)
    assert enc_g == enc_f
    assert sum(len(e[1]) for e in enc_g) > 5  # encounters happened
    for k in st_f:
        assert np.array_equal(st_g[k], st_f[k]), k
    assert st_f["score"].sum() > 0 and (st_f["occupant"] >= 0).any()


def test_grid_and_full_agree_with_networks_in_a_crowded_small_arena(monkeypatch):
    """Sensing through the grid changes the sums of a view by rounding only; with 64
    objects in the paper's 2 m arena the robots' motors (clipped) and everything
    after them stay the same over a short run."""
    config = ArenaConfig(n_robots=40, n_stations=20, migration_grace=5)
    (st_g, enc_g), (st_f, enc_f) = _run_both(monkeypatch, config, 40, networks=True)
    assert np.abs(st_g["pose"] - st_f["pose"]).max() < 1e-6
    assert enc_g == enc_f


def test_scale_to_robots_keeps_the_papers_density():
    assert ArenaConfig(scale_to_robots=4) == ArenaConfig()
    for n in (16, 64, 1024):
        c = ArenaConfig(scale_to_robots=n)
        assert c.n_robots == n and c.scale_to_robots is None
        assert c.width == c.height == pytest.approx(2.0 * math.sqrt(n / 4))
        area = c.width * c.height
        assert c.n_stations / area == pytest.approx(10 / 4)
        assert len(c.boxes) / area == pytest.approx(3 / 4)
        assert ArenaConfig.model_validate_json(c.model_dump_json()) == c


def test_scale_to_robots_refuses_what_it_sets_and_bad_values():
    with pytest.raises(ValueError, match="do not give width"):
        ArenaConfig(scale_to_robots=16, width=3.0)
    for bad in (0, 5000, True, 2.0):
        with pytest.raises(ValueError, match="scale_to_robots"):
            ArenaConfig(scale_to_robots=bad)


def test_caps_take_large_swarms_and_an_impossible_one_is_one_line():
    from swarmevo.arena.layout import LayoutError, check_feasible

    c = ArenaConfig(n_robots=4096, n_stations=1024, width=100.0, height=100.0)
    check_feasible(c)
    with pytest.raises(ValueError, match="n_robots must be at most 4096"):
        ArenaConfig(n_robots=4097)
    with pytest.raises(LayoutError) as err:
        check_feasible(ArenaConfig(n_robots=4000))  # the paper's 2 m arena
    assert "\n" not in str(err.value) and "could not place 4000 robots" in str(err.value)


def test_one_arena_on_two_threads_is_the_one_thread_bits():
    """A large arena alone splits its sensing over the threads: the same bits."""
    import numba

    from swarmevo.genome import Genome

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two Numba threads")
    states = []
    for threads in (2, 1):
        b = ArenaBatch(ArenaConfig(scale_to_robots=256, migration_grace=50), [5])
        g = np.random.default_rng(3)
        b.set_genomes([[Genome.random(g, "H", hidden=5) for _ in range(256)]])
        previous = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            e = b.run(30)
            if threads == 2:
                assert b._wide is not None and b._params.net_group == 16
        finally:
            numba.set_num_threads(previous)
        states.append((b.state_dict()["state"], e.tick.tolist(), e.robot_a.tolist()))
    (a, ta, ra), (c, tc, rc) = states
    assert ta == tc and ra == rc
    for k in a:
        assert np.array_equal(a[k], c[k]), k


@pytest.mark.parametrize("n_robots", [4, 16, 255, 256, 257, 300, 1024, 4096])
def test_net_groups_divide_the_robots_and_only_a_large_grid_arena_has_several(n_robots):
    for grid in (False, True):
        g = batch_module.net_group(n_robots, grid)
        assert n_robots % g == 0
        if not grid or n_robots < batch_module._WIDE_ROBOTS:
            assert g == n_robots
        elif g < n_robots:
            assert batch_module._MIN_NET_GROUP <= g <= n_robots // batch_module._NET_GROUPS
    assert batch_module.net_group(1024, True) == 64
    assert batch_module.net_group(257, True) == 257  # a prime: one group


def test_networks_stepped_in_groups_are_the_bits_of_one_group_per_arena(monkeypatch):
    """Two arenas of 320 robots (groups of 20) run the bits they run with every
    arena's networks in one group, serially and with the groups over two threads."""
    import numba

    from swarmevo.genome import Genome

    def run(threads, one_group):
        if one_group:
            monkeypatch.setattr(batch_module, "net_group", lambda n, grid: n)
        else:
            monkeypatch.undo()
        b = ArenaBatch(ArenaConfig(scale_to_robots=320, migration_grace=50), [5, 6])
        assert b._params.net_group == (320 if one_group else 20)
        g = np.random.default_rng(4)
        b.set_genomes([[Genome.random(g, "H", hidden=5) for _ in range(320)]
                       for _ in range(2)])
        previous = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            e = b.run(20)
        finally:
            numba.set_num_threads(previous)
        return b.state_dict()["state"], e.tick.tolist(), e.robot_a.tolist()

    runs = [run(1, True), run(1, False)]
    if numba.config.NUMBA_NUM_THREADS >= 2:
        runs.append(run(2, False))
    first = runs[0]
    for other in runs[1:]:
        assert first[1:] == other[1:]
        for k in first[0]:
            assert np.array_equal(first[0][k], other[0][k]), k


def test_bucket_sort_is_a_stable_sort_of_the_events():
    """The events' order is that of a stable sort by tangent, ties (bin edges meeting
    a tangent, equal tangents) in their order, events at the cone's edges included."""
    from numba import njit

    from swarmevo.arena.vision_grid import _bucket_sort

    @njit
    def run(scratch, n, big_t):
        _bucket_sort(scratch, 0, n, 2 * n, 3 * n, 4 * n, 5 * n, 6 * n, n, big_t)

    rng = np.random.default_rng(5)
    big_t = math.tan(math.radians(36.0))
    for n in (1, 2, 3, 17, 60, 400):
        for spread in ("uniform", "ties", "clustered"):
            if spread == "uniform":
                t = rng.uniform(-big_t, big_t, n)
            elif spread == "ties":
                t = rng.choice([-big_t, -0.1, 0.0, 0.3, big_t], n)
            else:
                t = 0.2 + rng.uniform(-1e-9, 1e-9, n)
            scratch = np.zeros(7 * n + 1)
            scratch[:n] = t
            scratch[n:2 * n] = np.arctan(t)
            scratch[2 * n:3 * n] = np.arange(n)  # the codes say where each came from
            run(scratch, n, big_t)
            order = np.argsort(t, kind="stable")
            assert scratch[5 * n:6 * n].tolist() == order.tolist()
            assert scratch[3 * n:4 * n].tolist() == t[order].tolist()
            assert scratch[4 * n:5 * n].tolist() == np.arctan(t)[order].tolist()
