"""Colour training and keying of the vision boards (2.3): vision/colour.py."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from activecatch.vision.colour import MAX_COLOURS, ColourHistogram, ColourTable, lut_index

ORANGE = (255, 120, 20)
GREEN = (30, 200, 40)
BLUE = (20, 40, 220)
GREY = (128, 128, 128)


def _px(*colours):
    return np.array(colours, np.uint8).reshape(-1, 3)


def _stripes(*colours, width=8, height=6):
    """An image of vertical stripes, one per colour."""
    img = np.zeros((height, width * len(colours), 3), np.uint8)
    for k, c in enumerate(colours):
        img[:, k * width : (k + 1) * width] = c
    return img


def _reference_codes(table: ColourTable, image: np.ndarray) -> np.ndarray:
    """The look-up written out: flat bin index per pixel into the merged table."""
    return table.code_lut.reshape(-1)[lut_index(image, table.bits)]


def test_lut_index_by_hand():
    # (255, 120, 20) >> 3 = (31, 15, 2): 31 * 1024 + 15 * 32 + 2
    assert lut_index(_px(ORANGE))[0] == 31 * 1024 + 15 * 32 + 2
    assert lut_index(_px((0, 0, 0)))[0] == 0
    assert lut_index(_px((255, 255, 255)))[0] == 32**3 - 1
    # 4 bits: (15, 7, 1) -> 15 * 256 + 7 * 16 + 1
    assert lut_index(_px(ORANGE), bits=4)[0] == 15 * 256 + 7 * 16 + 1


def test_training_counts_threshold_and_growth():
    samples = _px(ORANGE, ORANGE, ORANGE, (250, 121, 17), (200, 10, 10))
    h = ColourHistogram.from_samples("orange", samples, min_count=1, grow=0)
    assert h.counts.sum() == 5
    assert h.counts[31, 15, 2] == 4 and h.counts[25, 1, 1] == 1
    assert h.in_bins.sum() == 2
    # threshold: the single stray sample no longer passes
    h2 = ColourHistogram.from_samples("orange", samples, min_count=2, grow=0)
    assert h2.in_bins.sum() == 1 and h2.in_bins[31, 15, 2]
    # growing by one bin: an interior bin becomes a 3x3x3 block, a corner bin 2x2x2
    one = ColourHistogram.from_samples("x", _px((100, 100, 100)), grow=1)
    assert one.in_bins.sum() == 27 and one.in_bins[11:14, 11:14, 11:14].all()
    corner = ColourHistogram.from_samples("x", _px((255, 255, 255)), grow=1)
    assert corner.in_bins.sum() == 8
    two = ColourHistogram.from_samples("x", _px((100, 100, 100)), grow=2)
    assert two.in_bins.sum() == 125


def test_from_image_and_add_samples():
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    mask = rng.random((20, 30)) < 0.3
    a = ColourHistogram.from_image("c", image, mask)
    b = ColourHistogram.from_samples("c", image[mask])
    np.testing.assert_array_equal(a.counts, b.counts)
    more = ColourHistogram.from_samples("c", image[~mask]).counts
    c = a.add_samples(image[~mask])
    np.testing.assert_array_equal(c.counts, a.counts + more)
    assert c.counts.sum() == image.shape[0] * image.shape[1]
    with pytest.raises(ValueError):
        ColourHistogram.from_image("c", image, mask[:, :-1])


def test_classify_synthetic_colours():
    table = ColourTable(
        [
            ColourHistogram.from_samples("orange", _px(ORANGE), grow=0),
            ColourHistogram.from_samples("green", _px(GREEN), grow=0),
        ]
    )
    img = _stripes(ORANGE, GREEN, BLUE, GREY, (248, 127, 23))  # last: same bin as orange
    masks = table.classify(img)
    assert set(masks) == {"orange", "green"}
    want_orange = np.zeros(img.shape[:2], bool)
    want_orange[:, 0:8] = True
    want_orange[:, 32:40] = True
    want_green = np.zeros(img.shape[:2], bool)
    want_green[:, 8:16] = True
    np.testing.assert_array_equal(masks["orange"], want_orange)
    np.testing.assert_array_equal(masks["green"], want_green)
    codes = table.codes(img)
    assert codes[0, 0] == 1 and codes[0, 8] == 2 and codes[0, 16] == 0


def test_growth_generalises_to_the_next_bin_only():
    near = (255, 128, 20)  # green bin 16, next to orange's 15
    far = (255, 136, 20)  # green bin 17, two bins away
    strict = ColourTable([ColourHistogram.from_samples("o", _px(ORANGE), grow=0)])
    grown = ColourTable([ColourHistogram.from_samples("o", _px(ORANGE), grow=1)])
    img = _stripes(ORANGE, near, far, width=1, height=1)
    np.testing.assert_array_equal(strict.classify(img)["o"][0], [True, False, False])
    np.testing.assert_array_equal(grown.classify(img)["o"][0], [True, True, False])


@pytest.mark.parametrize("bits", [4, 5, 6])
def test_fast_lookup_matches_the_written_out_index(bits):
    rng = np.random.default_rng(bits)
    samples = [rng.integers(0, 256, (60, 3), dtype=np.uint8) for _ in range(3)]
    hists = [
        ColourHistogram.from_samples(f"c{k}", s, bits=bits, grow=k % 2)
        for k, s in enumerate(samples)
    ]
    table = ColourTable(hists)
    image = rng.integers(0, 256, (50, 70, 3), dtype=np.uint8)
    # rows of trained colours, so that keyed pixels of every colour occur
    for k, s in enumerate(samples):
        image[k, :60] = s
    assert all((table.codes(image) & (1 << k)).any() for k in range(3))
    np.testing.assert_array_equal(table.codes(image), _reference_codes(table, image))
    masks = table.classify(image)
    for k, h in enumerate(hists):
        np.testing.assert_array_equal(masks[h.name], h.contains(image))
        np.testing.assert_array_equal(masks[h.name], (table.codes(image) >> k) & 1 == 1)


def test_non_contiguous_images_classify_like_their_copies():
    rng = np.random.default_rng(5)
    big = rng.integers(0, 256, (40, 60, 3), dtype=np.uint8)
    table = ColourTable([ColourHistogram.from_samples("c", big[:10, :10].reshape(-1, 3))])
    for view in (big[::2, ::3], big[:, ::-1], big[5:30, 7:50], big[..., ::-1]):
        np.testing.assert_array_equal(table.codes(view), table.codes(np.ascontiguousarray(view)))


@settings(max_examples=40, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(1, 50), st.just(3))), st.integers(0, 2))
def test_every_training_sample_is_keyed(samples, grow):
    table = ColourTable([ColourHistogram.from_samples("c", samples, grow=grow)])
    image = samples.reshape(1, -1, 3)
    assert table.classify(image)["c"].all()


def test_table_limits_and_lookup():
    hs = [ColourHistogram.from_samples(f"c{k}", _px((10 * k, 0, 0))) for k in range(4)]
    assert MAX_COLOURS == 3
    with pytest.raises(ValueError):
        ColourTable(hs)
    with pytest.raises(ValueError):
        ColourTable([hs[0], hs[0]])
    with pytest.raises(ValueError):
        ColourTable([hs[0], ColourHistogram.from_samples("b4", _px((0, 0, 0)), bits=4)])
    t = ColourTable(hs[:2])
    assert t.names == ("c0", "c1") and len(t) == 2 and t.bit("c1") == 2
    with pytest.raises(KeyError):
        t["nope"]
    t3 = t.with_colour(hs[2])
    assert t3.names == ("c0", "c1", "c2")
    replaced = t3.with_colour(ColourHistogram.from_samples("c1", _px(ORANGE)))
    assert replaced.names == ("c0", "c1", "c2")
    assert replaced["c1"].counts[31, 15, 2] == 1


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(11)
    table = ColourTable(
        [
            ColourHistogram.from_samples(
                "orange", rng.integers(0, 256, (300, 3), dtype=np.uint8), min_count=2, grow=1
            ),
            ColourHistogram.from_samples("green", _px(GREEN, GREEN), min_count=1, grow=0),
        ]
    )
    path = tmp_path / "board1.eeprom"  # written to exactly this name
    table.save(path)
    assert path.exists()
    back = ColourTable.load(path)
    assert back.names == table.names and back.bits == table.bits
    for a, b in zip(table.histograms, back.histograms):
        np.testing.assert_array_equal(a.counts, b.counts)
        np.testing.assert_array_equal(a.in_bins, b.in_bins)
        assert (a.min_count, a.grow) == (b.min_count, b.grow)
    image = rng.integers(0, 256, (40, 40, 3), dtype=np.uint8)
    np.testing.assert_array_equal(back.codes(image), table.codes(image))


def test_load_refuses_garbage(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a table")
    with pytest.raises(ValueError):
        ColourTable.load(bad)
    partial = tmp_path / "partial.npz"
    np.savez(partial, names=np.array(["a"]))
    with pytest.raises(ValueError):
        ColourTable.load(partial)


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((10, 10, 3), np.float32),
        np.zeros((10, 10), np.uint8),
        np.zeros((10, 10, 4), np.uint8),
        np.zeros((0, 10, 3), np.uint8),
        [[[0, 0, 0]]],
    ],
)
def test_bad_images_are_refused(image):
    table = ColourTable([ColourHistogram.from_samples("c", _px(ORANGE))])
    with pytest.raises(ValueError):
        table.classify(image)


def test_bad_training_is_refused():
    with pytest.raises(ValueError):
        ColourHistogram.from_samples("c", np.zeros((0, 3), np.uint8))
    with pytest.raises(ValueError):
        ColourHistogram.from_samples("c", np.zeros((5, 3), np.int32))
    with pytest.raises(ValueError):
        ColourHistogram.from_samples("c", _px(ORANGE), bits=8)
    with pytest.raises(ValueError):
        ColourHistogram.from_samples("", _px(ORANGE))
    with pytest.raises(ValueError):
        ColourHistogram.from_samples("c", _px(ORANGE), min_count=0)
