"""The Take type, calibration, filters (measured on the real takes) and retargeting by name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dnarig.anim.calibration import calibrate
from dnarig.anim.clip import Clip
from dnarig.anim.filters import high_frequency_energy, one_euro, peak_lags, savgol
from dnarig.anim.retarget import retarget
from dnarig.anim.take import Take
from dnarig.errors import ClipError
from dnarig.exchange import read_take
from dnarig.rigs.demo_head import demo_head

DATA = Path(__file__).resolve().parents[1] / "data" / "anim"
LLF = sorted(DATA.glob("llf_*.csv.gz")) + [DATA / "llv_dao.gesichter"]


def test_take_checks_its_input():
    with pytest.raises(ClipError, match="increase"):
        Take(("a",), [[0.0], [1.0]], [0.0, 0.0], [True, True], 30.0)
    with pytest.raises(ClipError, match="valid frame"):
        Take(("a",), [[0.0]], [0.0], [False], 30.0)
    with pytest.raises(ClipError, match="not finite"):
        Take(("a",), [[np.inf]], [0.0], [True], 30.0)


def test_resample_grid_ends_at_the_last_row_and_holds_the_edges():
    take = Take(("a",), [[np.nan], [1.0], [3.0], [np.nan]], [0.0, 0.1, 0.2, 0.3], [False, True, True, False], 10.0)
    out = take.resample(20.0)
    assert out.frame_count == 7  # 0 .. 0.3 s at 20 fps, through the last row
    np.testing.assert_allclose(out.values[:, 0], [1, 1, 1, 2, 3, 3, 3])
    assert out.meta["filled"].tolist() == [True, True, False, False, False, True, True]


def test_calibration_neutral_and_range():
    t = np.arange(200) / 30
    jaw = 0.1 + 0.5 * (np.sin(t * 3) > 0.9)  # rests at 0.1, opens to 0.6
    tongue = np.full(200, 0.02)
    tongue[50] = 0.05
    yaw = 0.2 + 0.1 * np.sin(t)
    take = Take(("jawOpen", "tongueOut", "leftEyeYaw"), np.stack([jaw, tongue, yaw], 1), t, np.ones(200, bool), 30.0)
    cal = calibrate(take, "auto", bipolar=("leftEyeYaw",))
    out = cal.apply(take.values)
    assert out[:, 0].min() == pytest.approx(0.0, abs=1e-6) and out[:, 0].max() == pytest.approx(1.0, abs=1e-6)
    assert out[:, 1].max() <= 0.07  # a curve the performer barely moves is not blown up
    assert np.median(out[:, 2]) == pytest.approx(0.0, abs=1e-6) and np.ptp(out[:, 2]) == pytest.approx(
        np.ptp(yaw), rel=1e-5)
    frame = calibrate(take, 0)
    assert frame.neutral[0] == pytest.approx(0.1)
    none = calibrate(take, "none")
    np.testing.assert_array_equal(none.apply(take.values), take.values)
    with pytest.raises(ClipError, match="outside"):
        calibrate(take, 500)


def test_savgol_keeps_cubics_and_one_euro_settles_on_a_step():
    t = np.linspace(-1, 1, 61)
    cubic = Clip(30.0, ("a",), (t ** 3 - t)[:, None])
    np.testing.assert_allclose(savgol(cubic).values, cubic.values, atol=1e-5)
    step = Clip(30.0, ("a",), (np.arange(90) >= 30).astype(np.float32)[:, None])
    out = one_euro(step).values[:, 0]
    assert out[29] == 0.0 and 0.2 < out[30] < 1.0 and out[45] > 0.99


@pytest.fixture(scope="module")
def real():
    """The ARKit curves of every Live Link Face take, on a regular grid at its own rate."""
    takes = [read_take(p).resample() for p in LLF]
    return [Clip(t.fps, t.names[:52], t.values[:, :52]) for t in takes]


@pytest.mark.parametrize("name", ["one-euro", "savgol"])
def test_filters_remove_jitter_without_lagging_peaks_on_the_real_takes(real, name):
    removed, lags = [], []
    for clip in real:
        out = one_euro(clip) if name == "one-euro" else savgol(clip)
        raw = clip.values.astype(np.float64)
        removed.append(1 - high_frequency_energy(out.values, clip.fps) / high_frequency_energy(raw, clip.fps))
        lags.append(peak_lags(raw, out.values))
    lag = np.concatenate(lags)
    assert len(lag) > 2000
    assert np.mean(removed) > (0.55 if name == "one-euro" else 0.75)  # of the energy above 8 Hz
    # frames; the bound: the typical peak, and 9 peaks in 10, at most 1 frame late
    assert np.mean(lag) <= 1.0 and np.median(lag) <= 1.0 and np.percentile(lag, 90) <= 1.0
    assert min(removed) > 0.4


def test_retarget_by_name_with_a_remap(tmp_path):
    dna = demo_head()
    clip = Clip(30.0, ("jaw", "CTRL_L_eye.tx", "CTRL_C_tongue_inOut.ty"), np.ones((4, 3)) * [0.5, 0.2, 1.0])
    remap = tmp_path / "remap.json"
    remap.write_text('{"jaw": "CTRL_C_jaw.ty"}')
    out, report = retarget(clip, dna, remap)
    assert out.names == ("CTRL_C_jaw.ty", "CTRL_L_eye.tx")  # the target's order
    np.testing.assert_allclose(out.values[0], [0.5, 0.2])
    assert report.missing == ("CTRL_C_tongue_inOut.ty",)
    assert len(report.extra) == 18 and "CTRL_R_eye.tx" in report.extra
    with pytest.raises(ClipError, match="none of the clip"):
        retarget(Clip(30.0, ("nope",), np.zeros((1, 1))), dna)
