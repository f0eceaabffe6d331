"""The HRV engine against NeuroKit2 itself, on the same R-peaks."""

import warnings

import neurokit2 as nk
import numpy as np
import pytest

from pipelines import hrv, spectra
from pipelines.cnm import by_name
from pipelines.config import load_config
from pipelines.errors import ConfigError
from pipelines.extract import load_windows

FS = 128


def reference(peaks, sampling_rate=FS):
    """neurokit2 with default arguments; None for a domain it cannot compute."""
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for fn in (nk.hrv_time, nk.hrv_frequency):
            try:
                out[fn.__name__] = fn(peaks, sampling_rate=sampling_rate).iloc[0].to_dict()
            except Exception:
                out[fn.__name__] = None
    return out


def assert_matches_neurokit(peaks, sampling_rate=FS):
    ours = hrv.hrv_features(peaks, sampling_rate)
    ref = reference(peaks, sampling_rate)
    for domain, names, rtol in (("hrv_time", hrv.TIME_FEATURES, 1e-9), ("hrv_frequency", hrv.FREQ_FEATURES, 1e-6)):
        for name in names:
            got = ours[name]
            if ref[domain] is None:
                assert np.isnan(got), f"{name}: neurokit2 cannot compute it, we gave {got}"
                continue
            want = ref[domain][name]
            if np.isnan(want):
                assert np.isnan(got), f"{name}: expected NaN, got {got}"
            else:
                assert got == pytest.approx(want, rel=rtol, abs=0), name


@pytest.fixture(scope="module")
def cohort_windows(tiny_extracted):
    return load_windows(tiny_extracted[0])[2]


@pytest.mark.parametrize("cnm", ["C5120_N6_M60", "C6400_N6_M72", "C10240_N2_M50", "C12800_N21_M99"])
def test_capsules_of_synthetic_windows_match_neurokit(cohort_windows, cnm):
    c = by_name([cnm], load_config(None))[0]
    starts = c.starts()
    for peaks in cohort_windows[:6:2]:
        for caps in hrv.capsule_peaks(peaks, starts, c.C)[:: max(1, c.N // 3)]:
            assert_matches_neurokit(caps)


def test_other_generator_and_sampling_rate_match_neurokit():
    """NeuroKit2's own ECGSYN model at 250 Hz, with its own peak detector (not our cohort)."""
    ecg = nk.ecg_simulate(duration=130, sampling_rate=250, heart_rate=72, heart_rate_std=6, random_state=3)
    _, info = nk.ecg_peaks(ecg, sampling_rate=250)
    peaks = np.asarray(info["ECG_R_Peaks"])
    for start, length in ((0, 40 * 250), (2000, 60 * 250), (0, 120 * 250)):
        seg = peaks[(peaks >= start) & (peaks < start + length)]
        assert_matches_neurokit(seg, 250)


def test_irregular_rhythm_with_ectopics_matches_neurokit():
    rng = np.random.default_rng(5)
    rr = rng.normal(0.85, 0.06, 140)
    rr[::17] *= 0.6  # premature beats
    rr[1::17] *= 1.4  # compensatory pauses
    peaks = np.round(np.cumsum(np.r_[0.3, rr]) * FS).astype(int)
    for length in (40, 75, 120):
        assert_matches_neurokit(peaks[peaks < length * FS])


@pytest.mark.parametrize("n_peaks", [0, 1, 2, 3, 4, 5, 8])
def test_capsules_with_few_beats_are_nan_exactly_where_neurokit_fails(n_peaks):
    peaks = np.array([10, 118, 230, 341, 450, 566, 672, 790])[:n_peaks]
    assert_matches_neurokit(peaks)


def test_fallback_when_the_spectrum_peaks_above_the_bands(monkeypatch):
    """A bigeminal rhythm puts its largest PSD bin above 0.5 Hz: the engine must see it."""
    calls = []
    full = spectra._welch_full
    monkeypatch.setattr(spectra, "_welch_full", lambda *a: calls.append(1) or full(*a))
    rr = np.tile([0.45, 1.15], 40)
    peaks = np.round(np.cumsum(np.r_[0.2, rr]) * FS).astype(int)
    assert_matches_neurokit(peaks[peaks < 60 * FS])
    assert calls, "the Parseval bound should have sent this capsule to the full Welch"


def test_batched_paths_agree_with_the_single_segment_api(cohort_windows):
    c = by_name(["C6400_N6_M72"], load_config(None))[0]
    peaks = cohort_windows[0]
    table = hrv.hrv_capsules(peaks, FS, c.starts(), c.C)
    assert list(table.columns) == ["capsule_start"] + hrv.ALL_FEATURES and len(table) == 6
    for k, caps in enumerate(hrv.capsule_peaks(peaks, c.starts(), c.C)):
        single = hrv.hrv_features(caps, FS)
        for name in hrv.ALL_FEATURES:
            assert table[name].iloc[k] == pytest.approx(single[name], rel=1e-12, nan_ok=True)
    X = hrv.hrv_batch(cohort_windows[:3], FS, c.starts(), c.C, ["HRV_RMSSD", "HRV_LF"], hrv.DEFAULT_OPTIONS)
    assert X.shape == (3, 6, 2) and X.dtype == np.float32
    assert X[0, :, 0] == pytest.approx(table["HRV_RMSSD"].to_numpy(), rel=1e-6)


def test_capsule_boundaries_are_half_open():
    peaks = np.array([0, 100, 200, 300, 400])
    got = hrv.capsule_peaks(peaks, np.array([0, 100]), 300)
    assert got[0].tolist() == [0, 100, 200] and got[1].tolist() == [100, 200, 300]


def test_heart_rate_and_feature_list_validation():
    peaks = np.arange(0, 60 * FS, FS)  # exactly 60 bpm
    assert hrv.hrv_features(peaks, FS, ["HR_Mean"])["HR_Mean"] == pytest.approx(60.0)
    with pytest.raises(ConfigError, match="HRV_Bogus"):
        hrv.hrv_features(peaks, FS, ["HRV_Bogus"])
    with pytest.raises(ConfigError, match="hrv.psd_method"):
        hrv.options_from_config(load_config(None, {"hrv": {"psd_method": "lomb"}}))
