"""The blob-detector board (2.3, 3.2.3, 3.4.3, 5.3.2): vision/board.py and vision/packet.py."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activecatch.vision import (
    MAX_BLOBS,
    Blob,
    BlobPacket,
    BoardClock,
    BoardParams,
    ColourHistogram,
    ColourTable,
    VisionBoard,
    blob_from_moments,
    boundary_length,
    compute_time,
    find_blobs,
    serial_time,
)

ORANGE = (255, 120, 20)
GREEN = (30, 200, 40)
BACKGROUND = (60, 70, 80)
H, W = 240, 256
FIELD = 1.0 / 60.0


def _table(*names_colours):
    pairs = names_colours or (("orange", ORANGE),)
    return ColourTable(
        [ColourHistogram.from_samples(n, np.array([c], np.uint8), grow=0) for n, c in pairs]
    )


def _board(params=None, seed=0, table=None, camera=1):
    return VisionBoard(camera, table or _table(), params or BoardParams(), np.random.default_rng(seed))


def _image():
    return np.full((H, W, 3), BACKGROUND, np.uint8)


def _disc_image(radius, centre=(128, 120)):
    img = _image()
    cv2.circle(img, centre, radius, ORANGE, -1)
    return img


def _angle_diff(a, b):
    """Difference of two axis angles (defined modulo pi)."""
    return abs(math.remainder(a - b, math.pi))


def _reference_blob(mask):
    """Blob statistics the slow way: covariance eigenvectors, y up, pixels as unit squares."""
    rows, cols = np.nonzero(mask)
    n = rows.size
    x = cols - cols.mean()
    y = -(rows - rows.mean())
    cov = np.array([[x @ x, x @ y], [x @ y, y @ y]]) + np.eye(2) * n / 12.0
    lam, vec = np.linalg.eigh(cov)
    major = vec[:, 1]  # largest spread: the smallest moment about it
    angle = math.atan2(major[1], major[0])
    angle = math.remainder(angle, math.pi)
    if angle <= -math.pi / 2:
        angle += math.pi
    return rows.mean(), cols.mean(), n, angle, math.sqrt(lam[1] / lam[0])


# --- blob statistics (3.2.3, eqs. 3.26-3.28) ------------------------------------------


def test_rectangles_by_hand():
    mask = np.zeros((60, 80), np.uint8)
    mask[10:15, 20:60] = 1  # 5 rows x 40 cols
    (b,) = find_blobs(mask)
    assert b.pixels == 200
    assert (b.row, b.col) == pytest.approx((12.0, 39.5))
    assert b.angle == pytest.approx(0.0, abs=1e-12)
    # unit-square pixels: I_x = 40 * 5^3 / 12, I_y = 5 * 40^3 / 12, sqrt of ratio = 40 / 5
    assert b.aspect == pytest.approx(8.0, rel=1e-12)
    (v,) = find_blobs(mask.T.copy())
    assert v.angle == pytest.approx(math.pi / 2)  # vertical: +pi/2, inside (-pi/2, pi/2]
    assert v.aspect == pytest.approx(8.0, rel=1e-12)
    assert (v.row, v.col) == pytest.approx((39.5, 12.0))


def test_one_pixel_line_and_single_pixel():
    mask = np.zeros((5, 30), bool)
    mask[2, 3:28] = True
    (b,) = find_blobs(mask)
    assert b.aspect == pytest.approx(25.0) and b.angle == pytest.approx(0.0, abs=1e-12)
    dot = np.zeros((5, 5), bool)
    dot[1, 3] = True
    (d,) = find_blobs(dot)
    assert (d.row, d.col, d.pixels, d.angle, d.aspect) == (1.0, 3.0, 1, 0.0, 1.0)


def test_diagonal_sign_convention():
    """Rows grow downward: a line rising to the right on screen has a positive angle."""
    n = 21
    up_right = np.zeros((30, 30), np.uint8)
    for k in range(n):
        up_right[25 - k, 4 + k] = 1
    (b,) = find_blobs(up_right)
    assert b.angle == pytest.approx(math.pi / 4)
    # by hand: x = y_up = k - 10, sum k^2 = 770; principal moments n/12 and 2*770 + n/12
    assert b.aspect == pytest.approx(math.sqrt((2 * 770 + n / 12) / (n / 12)))
    (d,) = find_blobs(up_right[::-1].copy())  # falling to the right
    assert d.angle == pytest.approx(-math.pi / 4)


def test_blob_from_moments_eqs_3_26_to_3_28_directly():
    # mu11 < 0 with y down means the blob rises to the right
    b = blob_from_moments(10.0, 50.0, 30.0, mu20=40.0, mu11=-30.0, mu02=40.0, row0=100, col0=200)
    assert (b.row, b.col) == (103.0, 205.0)
    assert b.angle == pytest.approx(math.pi / 4)
    i = 40.0 + 10.0 / 12.0
    assert b.aspect == pytest.approx(math.sqrt((i + 30.0) / (i - 30.0)))
    with pytest.raises(ValueError):
        blob_from_moments(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("radius", [3, 8, 20, 35])
def test_discs(radius):
    mask = np.zeros((100, 110), np.uint8)
    cv2.circle(mask, (55, 48), radius, 1, -1)
    (b,) = find_blobs(mask)
    assert (b.row, b.col) == pytest.approx((48.0, 55.0), abs=1e-9)
    assert b.pixels == int(mask.sum())
    assert b.pixels == pytest.approx(math.pi * radius**2, rel=0.05)
    assert b.aspect == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("cv_angle_deg", [0, 20, 45, 70, 90, 110, 135, 160, 180])
@pytest.mark.parametrize("axes", [(40, 10), (30, 15)])
def test_rotated_ellipses(cv_angle_deg, axes):
    mask = np.zeros((120, 120), np.uint8)
    # cv2.ellipse rotates from +x toward +row, clockwise on screen: our angle is minus it
    cv2.ellipse(mask, (60, 58), axes, cv_angle_deg, 0, 360, 1, -1)
    (b,) = find_blobs(mask)
    assert _angle_diff(b.angle, -math.radians(cv_angle_deg)) < 0.02
    assert -math.pi / 2 < b.angle <= math.pi / 2
    # a digital ellipse of half axes a, b spans 2a + 1 by 2b + 1 pixels
    assert b.aspect == pytest.approx((2 * axes[0] + 1) / (2 * axes[1] + 1), rel=0.03)
    # cv2's polygonal ellipse is not quite symmetric: its centre is off by < 0.1 px
    assert (b.row, b.col) == pytest.approx((58.0, 60.0), abs=0.15)
    ref = _reference_blob(mask)
    assert (b.row, b.col, b.pixels) == pytest.approx(ref[:3], abs=1e-9)
    assert _angle_diff(b.angle, ref[3]) < 1e-9 and b.aspect == pytest.approx(ref[4], rel=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 39), st.integers(0, 39)), min_size=3, max_size=12))
def test_polygons_match_the_slow_reference(points):
    mask = np.zeros((40, 40), np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.array(points, np.int32)), 1)
    (b,) = find_blobs(mask)  # a filled convex polygon is one blob
    row, col, n, angle, aspect = _reference_blob(mask)
    assert (b.row, b.col, b.pixels) == pytest.approx((row, col, n), abs=1e-9)
    assert b.aspect == pytest.approx(aspect, rel=1e-9)
    if aspect > 1 + 1e-6:
        assert _angle_diff(b.angle, angle) < 1e-6


def test_several_blobs_largest_first_at_most_ten():
    mask = np.zeros((200, 240), np.uint8)
    radii = [2, 9, 4, 11, 6, 3, 13, 8, 5, 12, 7, 10]
    centres = [(20 + 40 * (k % 6), 30 + 80 * (k // 6)) for k in range(len(radii))]  # (col, row)
    for r, c in zip(radii, centres):
        cv2.circle(mask, c, r, 1, -1)
    blobs = find_blobs(mask)
    assert len(blobs) == MAX_BLOBS
    sizes = [b.pixels for b in blobs]
    assert sizes == sorted(sizes, reverse=True)
    by_radius = sorted(zip(radii, centres), reverse=True)[:MAX_BLOBS]  # the two smallest drop
    for b, (r, (c, rw)) in zip(blobs, by_radius):
        assert (b.col, b.row) == pytest.approx((c, rw), abs=1e-9)
    assert len(find_blobs(mask, max_blobs=3)) == 3
    assert [b.pixels for b in find_blobs(mask, min_pixels=200)] == [p for p in sizes if p >= 200]
    # 8-connectivity: two squares touching at a corner are one blob
    corner = np.zeros((10, 10), np.uint8)
    corner[1:4, 1:4] = 1
    corner[4:7, 4:7] = 1
    assert len(find_blobs(corner)) == 1
    assert find_blobs(np.zeros((10, 10), np.uint8)) == ()


def test_boundary_length():
    m = np.zeros((20, 30), bool)
    m[2:7, 3:15] = True  # 5 x 12
    assert boundary_length(m) == 2 * (5 + 12)
    m[10, 20] = True
    assert boundary_length(m) == 2 * (5 + 12) + 4
    full = np.ones((4, 6), np.uint8)  # the outside of the mask counts as unset
    assert boundary_length(full) == 20


# --- packets ----------------------------------------------------------------------------


def test_packet_rules():
    big, small = Blob(1.0, 2.0, 50, 0.3, 2.0), Blob(5.0, 6.0, 10, -0.2, 1.0)
    p = BlobPacket(2, "orange", 7, 1.0, 1.035, [big, small])
    assert p.blobs == (big, small) and p.largest is big
    assert p.latency == pytest.approx(0.035)
    assert BlobPacket(1, "orange", 0, 0.0, 0.03).largest is None
    with pytest.raises(ValueError):
        BlobPacket(1, "orange", 0, 0.0, 0.03, (small, big))  # not largest first
    with pytest.raises(ValueError):
        BlobPacket(1, "orange", 0, 0.0, 0.03, (small,) * 11)
    with pytest.raises(ValueError):
        BlobPacket(1, "orange", 0, 1.0, 0.5)  # arrives before capture
    with pytest.raises(ValueError):
        BlobPacket(3, "orange", 0, 0.0, 0.03)
    with pytest.raises(ValueError):
        Blob(1.0, 1.0, 5, -math.pi / 2, 1.0)  # the range is (-pi/2, pi/2]
    with pytest.raises(ValueError):
        Blob(1.0, 1.0, 5, 0.0, 0.9)
    with pytest.raises(ValueError):
        Blob(1.0, float("nan"), 5, 0.0, 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        big.row = 3.0


# --- the board ------------------------------------------------------------------------


def test_board_packet_contents():
    img = _disc_image(12, centre=(100, 90))
    cv2.ellipse(img, (190, 160), (25, 6), -30, 0, 360, ORANGE, -1)
    board = _board(camera=2)
    p = board.process(img, 0.5)
    assert (p.camera, p.colour, p.frame_count, p.t_capture) == (2, "orange", 0, 0.5)
    assert len(p.blobs) == 2
    assert p.largest.pixels > p.blobs[1].pixels
    disc = next(b for b in p.blobs if b.aspect < 1.1)
    rod = next(b for b in p.blobs if b.aspect > 3)
    assert (disc.row, disc.col) == pytest.approx((90.0, 100.0))
    assert (rod.row, rod.col) == pytest.approx((160.0, 190.0), abs=0.15)
    assert _angle_diff(rod.angle, math.radians(30)) < 0.03  # cv2 -30 deg is counter-clockwise
    empty = board.process(_image(), 0.5 + FIELD)
    assert empty.blobs == () and empty.largest is None and empty.frame_count == 1


def test_unused_border_is_not_seen():
    p = BoardParams()
    img = _image()
    img[0 : p.border_rows, 100:110] = ORANGE  # inside the top border only
    img[100:110, W - p.border_cols : W] = ORANGE  # right border only
    img[50:60, p.border_cols - 4 : p.border_cols + 6] = ORANGE  # straddles the left border
    (b,) = _board().analyse(img).blobs["orange"]
    assert b.pixels == 10 * 6
    assert b.col == pytest.approx(p.border_cols + 2.5)


def test_frame_count_and_arrival_time_by_hand():
    params = BoardParams(jitter_sd_s=0.0)
    board = _board(params)
    img = _image()
    img[100:110, 100:120] = ORANGE  # 200 pixels, 60 edges
    for k in range(3):
        t = 2.0 + k * FIELD
        pkt = board.process(img, t)
        want = (
            params.readout_s
            + params.compute_base_s + 200 * params.compute_per_pixel_s
            + 60 * params.compute_per_edge_s + params.compute_per_blob_s
            + (params.header_bytes + params.bytes_per_blob) * 10 / 38400.0
        )
        assert pkt.frame_count == k and pkt.t_arrival == pytest.approx(t + want, abs=1e-12)
    assert board.frame_count == 3


def test_mean_latency_near_0035_s():
    """3.4.3: the measured delay is ~0.035 s for a ball."""
    board = _board(seed=42)
    img = _disc_image(20)  # a ball ~2.4 m away (f ~ 1460 px, radius 0.0325 m)
    lat = []
    for k in range(600):
        p = board.process(img, k * FIELD)
        assert p is not None  # the reference ball does not overrun
        lat.append(p.latency)
    lat = np.array(lat)
    assert abs(lat.mean() - 0.035) < 0.001
    assert 0 < lat.std() < 0.001  # jitter present but small


def test_latency_grows_with_blob_size_and_raggedness():
    params = BoardParams(jitter_sd_s=0.0)
    lat = []
    for r in (3, 8, 14, 20):
        lat.append(_board(params).process(_disc_image(r), 0.0).latency)
    assert all(a < b for a, b in zip(lat, lat[1:]))
    square = _image()
    square[60:80, 60:80] = ORANGE  # 400 px, 80 edges
    bar = _image()
    bar[60:62, 20:220] = ORANGE  # 400 px, 404 edges
    ls = _board(params).process(square, 0.0).latency
    lb = _board(params).process(bar, 0.0).latency
    assert lb - ls == pytest.approx((404 - 80) * params.compute_per_edge_s)
    # more blobs: more computing and longer packets (2.3)
    two = square.copy()
    two[150:170, 150:170] = ORANGE
    l2 = _board(params).process(two, 0.0).latency
    assert l2 > ls


def test_overrun_drops_output_to_30_hz():
    """5.3.2: work longer than a field period misses the next field."""
    img = _disc_image(10)
    slow = BoardParams(compute_base_s=0.020, jitter_sd_s=0.0)  # > 1/60 s, < 2/60 s
    board = _board(slow)
    out = [board.process(img, k * FIELD) for k in range(60)]
    got = [p for p in out if p is not None]
    assert len(got) == 30 and [p.frame_count for p in got] == list(range(0, 60, 2))
    assert board.frame_count == 60
    slower = _board(BoardParams(compute_base_s=0.040, jitter_sd_s=0.0))  # > 2/60 s
    assert sum(slower.process(img, k * FIELD) is not None for k in range(60)) == 20
    normal = _board()
    assert all(normal.process(img, k * FIELD) is not None for k in range(60))
    # with the thesis's parameters a big blob (ball close to the eyes) overruns on its own
    big = _board()
    assert sum(big.process(_disc_image(60), k * FIELD) is not None for k in range(60)) == 30


def test_board_clock_rules():
    clock = BoardClock(BoardParams())
    with pytest.raises(ValueError):
        clock.finish(0.01, 1)
    assert clock.admit(0.0) == 0
    with pytest.raises(ValueError):
        clock.admit(FIELD)  # the admitted field was not finished
    t_arr = clock.finish(0.01, 1)
    assert t_arr == pytest.approx(FIELD + 0.01 + serial_time(clock.params, 1))
    with pytest.raises(ValueError):
        clock.admit(0.0)  # time must go forward
    with pytest.raises(ValueError):
        clock.admit(float("nan"))
    assert serial_time(BoardParams(), 0) == pytest.approx(4 * 10 / 38400)
    assert compute_time(BoardParams(), 0, 0, 0) == BoardParams().compute_base_s


def test_determinism_with_a_seed():
    img = _disc_image(18)
    runs = []
    for seed in (7, 7, 8):
        board = _board(seed=seed)
        runs.append([board.process(img, k * FIELD) for k in range(30)])
    assert runs[0] == runs[1]
    assert [p.t_arrival for p in runs[0]] != [p.t_arrival for p in runs[2]]


def test_several_colours():
    table = _table(("orange", ORANGE), ("green", GREEN))
    img = _disc_image(10, centre=(80, 80))
    cv2.circle(img, (170, 150), 15, GREEN, -1)
    board = _board(table=table, params=BoardParams(jitter_sd_s=0.0))
    packets = board.process_all(img, 1.0)
    assert set(packets) == {"orange", "green"}
    assert packets["orange"].largest.col == pytest.approx(80.0)
    assert packets["green"].largest.col == pytest.approx(170.0)
    assert packets["green"].t_arrival == packets["orange"].t_arrival
    # the work counts both colours
    only = _board(params=BoardParams(jitter_sd_s=0.0)).process(img, 1.0)
    assert packets["orange"].t_arrival > only.t_arrival
    assert _board(table=table).process(img, 1.0).colour == "orange"  # process: first colour


def test_binary_view_and_file(tmp_path):
    table = _table(("orange", ORANGE), ("green", GREEN))
    board = _board(table=table)
    img = _disc_image(10, centre=(80, 80))
    img[150:160, 150:160] = GREEN
    img[0:3, 0:3] = ORANGE  # in the unused border
    view = board.binary_view(img)
    assert view.shape == (H, W) and view.dtype == np.uint8
    assert view[80, 80] == 255 and view[155, 155] == 170 and view[1, 1] == 0 and view[120, 200] == 0
    assert set(np.unique(view)) == {0, 170, 255}
    path = board.save_binary_view(img, tmp_path / "fig2-5.png", annotate=False)
    np.testing.assert_array_equal(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE), view)
    annotated = board.save_binary_view(img, tmp_path / "fig2-5-annotated.png")
    marked = cv2.imread(str(annotated), cv2.IMREAD_GRAYSCALE)
    assert marked[80, 80] == 128  # centre cross
    assert board.frame_count == 0  # views do not advance the board
    with pytest.raises(ValueError):
        board.save_binary_view(img, tmp_path / "no_extension")


def test_non_contiguous_image_is_fine():
    big = np.full((2 * H, 2 * W, 3), BACKGROUND, np.uint8)
    cv2.circle(big, (256, 240), 30, ORANGE, -1)
    view = big[::2, ::2]
    a = _board().analyse(view).blobs
    b = _board().analyse(np.ascontiguousarray(view)).blobs
    assert a == b and len(a["orange"]) == 1


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((H, W), np.uint8),
        np.zeros((W, H, 3), np.uint8),
        np.zeros((H, W, 4), np.uint8),
        np.zeros((H, W, 3), np.float64),
        np.zeros((0, W, 3), np.uint8),
        np.zeros((H // 2, W, 3), np.uint8),
        None,
    ],
)
def test_bad_images_are_refused(image):
    board = _board()
    with pytest.raises(ValueError) as err:
        board.process(image, 0.0)
    assert "\n" not in str(err.value)
    assert board.frame_count == 0


def test_bad_construction_is_refused():
    with pytest.raises(ValueError):
        _board(camera=0)
    with pytest.raises(ValueError):
        VisionBoard(1, ColourTable([]), BoardParams(), np.random.default_rng(0))
    with pytest.raises(ValueError):
        VisionBoard(1, _table(), BoardParams(), 0)
    with pytest.raises(ValueError):
        BoardParams(max_blobs=11)
    with pytest.raises(ValueError):
        BoardParams(compute_base_s=-1.0)
    with pytest.raises(ValueError):
        BoardParams(border_cols=128)
