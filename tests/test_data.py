import shutil

import numpy as np
import pytest
import wfdb

from pipelines.data import describe, list_recordings, read_edf, read_recording, read_wfdb
from helpers import sine_ecg, write_edf  # noqa: F401 (re-exported for older imports)
from pipelines.errors import DataError


def test_reads_synthetic_edf(tiny_cohort):
    dest, _ = tiny_cohort
    rec = read_edf(dest / "01F_1.edf")
    assert rec.subject == "01F" and rec.trial == 1 and rec.sampling_rate == 128
    assert rec.ecg.size == 30 * 60 * 128 and 0.05 < rec.ecg.std() < 2  # mV
    assert rec.events_s.size > 0 and np.all(np.diff(rec.events_s) > 0)


def test_resamples_other_rates_and_finds_ekg_by_label(tmp_path):
    x = sine_ecg(256, 60)
    write_edf(tmp_path / "07M_2.edf", [x, x * 0], ["EKG lead II", "EEG C3"], 256, events=[10.0, 20.0])
    rec = read_edf(tmp_path / "07M_2.edf", sampling_rate=128)
    assert rec.original_rate == 256 and rec.ecg.size == 60 * 128
    assert rec.subject == "07M" and rec.trial == 2
    t = np.arange(rec.ecg.size) / 128
    assert np.corrcoef(rec.ecg[200:-200], np.sin(2 * np.pi * 1.2 * t)[200:-200])[0, 1] > 0.999


def test_ecg_channel_option_and_missing_ecg_error(tmp_path):
    x = sine_ecg(128, 30)
    write_edf(tmp_path / "a_1.edf", [x, x], ["EEG Fp1", "Heart"], 128, events=[5.0])
    with pytest.raises(DataError, match=r"no ECG channel.*EEG Fp1, Heart.*--ecg-channel"):
        read_edf(tmp_path / "a_1.edf")
    assert read_edf(tmp_path / "a_1.edf", ecg_channel="heart").ecg.size == 30 * 128
    with pytest.raises(DataError, match="no channel named 'Pulse'"):
        read_edf(tmp_path / "a_1.edf", ecg_channel="Pulse")


def test_truncated_and_corrupt_edf(tiny_cohort, tmp_path):
    dest, _ = tiny_cohort
    src = dest / "01F_1.edf"
    trunc = tmp_path / "01F_1.edf"
    trunc.write_bytes(src.read_bytes()[: src.stat().st_size // 3])
    shutil.copy(dest / "01F_1_annotations.edf", tmp_path)
    with pytest.raises(DataError, match=r"01F_1.edf"):
        read_edf(trunc)
    junk = tmp_path / "02F_1.edf"
    junk.write_bytes(b"this is not an EDF file" * 50)
    with pytest.raises(DataError, match=r"02F_1.edf: not a readable EDF"):
        read_edf(junk)


def test_annotation_file_missing_or_unreadable(tmp_path):
    x = sine_ecg(128, 30)
    write_edf(tmp_path / "b_1.edf", [x], ["ECG"], 128)
    with pytest.raises(DataError, match=r"b_1_annotations.edf: annotation file not found"):
        read_edf(tmp_path / "b_1.edf")
    (tmp_path / "b_1_annotations.edf").write_bytes(b"garbage")
    with pytest.raises(DataError, match=r"b_1_annotations.edf: annotation file is not a readable"):
        read_edf(tmp_path / "b_1.edf")


def test_events_outside_recording_are_dropped_with_warning(tmp_path):
    x = sine_ecg(128, 60)
    write_edf(tmp_path / "c_1.edf", [x], ["ECG"], 128, events=[10.0, 30.0, 500.0, 900.0])
    with pytest.warns(UserWarning, match="2 event"):
        rec = read_edf(tmp_path / "c_1.edf")
    assert rec.events_s.tolist() == [10.0, 30.0] and rec.dropped_events == 2


def test_wfdb_record_reads_like_edf(tmp_path):
    fs = 250
    x = sine_ecg(fs, 40)
    wfdb.wrsamp("09F_1", fs=fs, units=["mV", "mV"], sig_name=["ECG", "RESP"],
                p_signal=np.column_stack([x, x * 0.1]), write_dir=str(tmp_path))
    wfdb.wrann("09F_1", "atr", np.array([fs * 10, fs * 25]), np.array(["N", "N"]), write_dir=str(tmp_path))
    rec = read_recording(tmp_path / "09F_1.hea", event_annotation="atr")
    assert rec.subject == "09F" and rec.original_rate == 250 and rec.sampling_rate == 128
    assert rec.ecg.size == 40 * 128
    assert np.allclose(rec.events_s, [10.0, 25.0])
    assert read_recording(tmp_path / "09F_1.hea").events_s.size == 0  # default: no event annotation
    (tmp_path / "09F_1.atr").unlink()
    with pytest.raises(DataError, match="09F_1.atr: annotation file not found"):
        read_wfdb(tmp_path / "09F_1", event_annotation="atr")
    assert read_wfdb(tmp_path / "09F_1", event_annotation="atr", require_events=False).events_s.size == 0


@pytest.mark.parametrize("labels, expected", [
    (["Resp", "MLII", "V5"], 1), (["Lead II", "EEG"], 0), (["PPG", "aVF"], 1), (["DIII"], 0),
    (["V1", "ECG chest"], 1),  # a label that says ECG wins over a lead name
])
def test_standard_lead_names_are_ecg_channels(labels, expected):
    from pathlib import Path

    from pipelines.data import find_ecg_channel

    assert find_ecg_channel(labels, None, Path("r.hea")) == expected


def test_a_recording_without_events_reads_unless_events_are_required(tmp_path):
    write_edf(tmp_path / "e_1.edf", [sine_ecg(128, 30)], ["II"], 128)
    assert read_recording(tmp_path / "e_1.edf").events_s.size == 0
    with pytest.raises(DataError, match="annotation file not found"):
        read_recording(tmp_path / "e_1.edf", require_events=True)


def test_list_and_describe(tiny_cohort, tmp_path):
    dest, _ = tiny_cohort
    files = list_recordings(dest)
    assert [f.name for f in files] == ["01F_1.edf", "02F_1.edf", "03F_1.edf"]
    info = describe(files[0])
    assert len(info["channels"]) == 7 and info["duration_s"] == 1800
    with pytest.raises(DataError, match="does not exist"):
        list_recordings(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="holds no recordings"):
        list_recordings(tmp_path / "empty")
