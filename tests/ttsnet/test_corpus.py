"""Corpus files: the exact layout, round trips and a clear error for every bad file."""

import json
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ttsnet.corpus import Corpus, Event, Recording, load_corpus, requests_corpus, save_corpus

CHANNELS = ["a.x", "b.y", "c.z"]
INSTRUMENTS = ["knife", "clamp"]


def small_corpus(channels=CHANNELS, instruments=INSTRUMENTS, subjects=("P1", "P2"), n=30, seed=0):
    rng = np.random.default_rng(seed)
    recs, events = {}, []
    for s in subjects:
        for t in (1, 2):
            x = np.round(rng.normal(size=(n, len(channels))), 3)
            x[rng.random(x.shape) < 0.1] = np.nan
            recs[(s, t)] = Recording(s, t, x)
            events.append(Event(s, t, 2, 10, "keep", None))
            events.append(Event(s, t, 12, 20, "give", instruments[t % len(instruments)]))
    return Corpus(20.0, list(channels), list(instruments), events, recs)


def write(tmp_path, corpus=None):
    d = tmp_path / "c"
    save_corpus(corpus or small_corpus(), d)
    return d


def lines_of(path):
    return path.read_text().splitlines()


def put(path, lines):
    path.write_text("\n".join(lines) + "\n")


def set_fields(path, index, fields):
    """Rewrite line ``index`` (0 = header) of a CSV file with ``{column position: value}``."""
    ls = lines_of(path)
    row = ls[index].split(",")
    for column, value in fields.items():
        row[column] = value
    ls[index] = ",".join(row)
    put(path, ls)


def assert_error(d, file, line, field=None, **kw):
    with pytest.raises(ValueError) as info:
        load_corpus(d, **kw)
    msg = str(info.value)
    assert file in msg and f"line {line}" in msg, msg
    if field is not None:
        assert f"'{field}'" in msg, msg
    return msg


# ----------------------------------------------------------------------------- valid corpora
def test_round_trip_keeps_meta_events_and_signals_with_nan(tmp_path):
    c = small_corpus()
    back = load_corpus(write(tmp_path, c))
    assert back.channels == CHANNELS and back.instruments == INSTRUMENTS and back.rate_hz == 20.0
    assert back.events == c.events
    assert list(back.recordings) == list(c.recordings)
    for k, r in c.recordings.items():
        assert np.array_equal(back.recordings[k].signals, r.signals, equal_nan=True)


def test_files_have_the_exact_headers_of_the_layout(tmp_path):
    d = write(tmp_path)
    assert lines_of(d / "events.csv")[0] == "subject,trial,start_frame,end_frame,label,instrument"
    assert lines_of(d / "signals.csv")[0] == "subject,trial,frame,a.x,b.y,c.z"
    assert json.loads((d / "meta.json").read_text()) == {
        "rate_hz": 20.0, "channels": CHANNELS, "instruments": INSTRUMENTS}
    assert lines_of(d / "events.csv")[1] == "P1,1,2,10,keep,"


def test_dropout_is_written_as_an_empty_field(tmp_path):
    c = small_corpus()
    c.recordings[("P1", 1)].signals[0] = [np.nan, 1.5, np.nan]
    d = write(tmp_path, c)
    assert lines_of(d / "signals.csv")[1] == "P1,1,0,,1.5,"


def test_corpus_without_signals_loads_for_next_instrument_prediction(tmp_path):
    d = write(tmp_path)
    (d / "signals.csv").unlink()
    c = load_corpus(d)
    assert c.recordings == {} and len(c.events) == 8
    assert c.instrument_sequences()[("P1", 1)] == ["clamp"]


def write_events_only(tmp_path, rows, instruments=("knife", "clamp")):
    """An events-only corpus: meta.json with no channels, events.csv, no signals.csv."""
    d = tmp_path / "events_only"
    d.mkdir(parents=True)
    (d / "meta.json").write_text(json.dumps({"rate_hz": 20, "channels": [],
                                             "instruments": list(instruments)}))
    (d / "events.csv").write_text("subject,trial,start_frame,end_frame,label,instrument\n"
                                  + "\n".join(rows) + "\n")
    return d


def test_an_events_only_corpus_loads_with_no_channels_and_no_recordings(tmp_path):
    d = write_events_only(tmp_path, ["A,1,0,5,give,knife", "A,1,5,9,keep,", "B,1,0,5,give,clamp"])
    c = load_corpus(d)
    assert c.events_only and c.channels == [] and c.recordings == {}
    assert c.instrument_sequences() == {("A", 1): ["knife"], ("B", 1): ["clamp"]}
    save_corpus(c, tmp_path / "again")
    assert not (tmp_path / "again" / "signals.csv").exists()


def test_event_fields_written_as_whole_numbers_read_as_in_signals_csv_and_others_are_errors(
        tmp_path):
    d = write_events_only(tmp_path / "a", ["A,1.0,0,5e0,give,knife", "B,1,0.0,5,give,clamp"])
    assert [(e.trial, e.start, e.end) for e in load_corpus(d).events] == [(1, 0, 5), (1, 0, 5)]
    for bad, field in (("A,1.5,0,5,give,knife", "trial"), ("A,1,0,5.5,give,knife", "end_frame"),
                       ("A,1,nan,5,give,knife", "start_frame")):
        d = write_events_only(tmp_path / field, [bad, "B,1,0,5,give,clamp"])
        with pytest.raises(ValueError, match=f"line 2: field '{field}': expected an integer"):
            load_corpus(d)


def test_an_events_only_corpus_with_a_signals_file_is_an_error(tmp_path):
    d = write_events_only(tmp_path, ["A,1,0,5,give,knife"])
    (d / "signals.csv").write_text("subject,trial,frame\nA,1,0\n")
    with pytest.raises(ValueError, match="lists no channels .*remove signals.csv"):
        load_corpus(d, signals=False)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(names=st.lists(st.text(string.ascii_letters + "_-. ", min_size=1, max_size=8)
                      .filter(str.strip), min_size=1, max_size=12, unique=True),
       lengths=st.lists(st.integers(0, 40), min_size=2, max_size=6), seed=st.integers(0, 99))
def test_any_events_only_corpus_round_trips_its_request_sequences(tmp_path_factory, names,
                                                                  lengths, seed):
    rng = np.random.default_rng(seed)
    events = [Event(f"S{s}", 1, 3 * k, 3 * k + 2, "give", names[rng.integers(len(names))])
              for s, n in enumerate(lengths) for k in range(n)]
    corpus = Corpus(20.0, [], names, events)
    d = tmp_path_factory.mktemp("events_only")
    save_corpus(corpus, d)
    back = load_corpus(d)
    assert back.events_only and back.instruments == names
    assert back.instrument_sequences() == corpus.instrument_sequences()


def test_events_only_check_names_overlaps_unknown_instruments_silent_subjects_and_folds(
        tmp_path, capsys):
    from ornurse.cli import main

    cases = [(["A,1,0,5,give,knife", "A,1,3,8,give,clamp", "B,1,0,5,give,knife"],
              "overlaps [0, 5)"),
             (["A,1,0,5,give,knife", "B,1,0,5,give,scalpel"], "unknown instrument 'scalpel'"),
             (["A,1,0,5,give,knife", "A,1,5,9,give,clamp", "B,1,0,5,keep,"],
              "subject 'B' has no instrument requests"),
             (["A,1,0,5,give,knife", "A,1,5,9,give,clamp", "B,1,0,5,give,clamp"],
              "without subject 'A' every request is for 'clamp'")]
    for k, (rows, message) in enumerate(cases):
        d = write_events_only(tmp_path / str(k), rows)
        assert main(["corpus", "check", str(d), "--events-only"]) == 2
        assert message in capsys.readouterr().err
    good = write_events_only(tmp_path / "good", ["A,1,0,5,give,knife", "A,1,5,9,give,clamp",
                                                  "B,1,0,5,give,clamp", "B,1,5,9,give,knife"])
    assert main(["corpus", "check", str(good), "--events-only"]) == 0
    assert "(signals.csv not read: --events-only)" in capsys.readouterr().out


def test_the_check_counts_give_events_that_name_no_instrument(tmp_path, capsys):
    from ornurse.cli import main

    d = write_events_only(tmp_path, ["A,1,0,5,give,knife", "A,1,5,9,give,", "A,1,9,12,give,clamp",
                                     "B,1,0,5,give,clamp", "B,1,5,9,give,knife"])
    assert main(["corpus", "check", str(d), "--events-only"]) == 0
    assert "requests: knife 2, clamp 2; 1 give events name no instrument" in \
        capsys.readouterr().out


def test_signals_false_skips_signals_even_if_present(tmp_path):
    c = load_corpus(write(tmp_path), signals=False)
    assert c.recordings == {}
    with pytest.raises(ValueError, match="no signals for this recording"):
        c.event_segments()


def test_helpers_subjects_segments_labels_sequences(tmp_path):
    c = load_corpus(write(tmp_path))
    assert c.subjects == ["P1", "P2"]
    segs = c.event_segments()
    assert [s.shape for s in segs[:2]] == [(8, 3), (8, 3)]
    assert np.array_equal(segs[1], c.recordings[("P1", 1)].signals[12:20], equal_nan=True)
    assert c.labels().tolist() == [0, 1] * 4
    stats = c.statistics()
    assert stats["events_per_label"] == {"keep": 4, "give": 4}
    assert stats["n_frames"] == 120


ids = st.text(alphabet=string.ascii_letters + string.digits + "_-", min_size=1, max_size=6)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(channels=st.lists(ids.map(lambda s: "ch." + s), min_size=1, max_size=7, unique=True),
       instruments=st.lists(ids, min_size=1, max_size=5, unique=True),
       subjects=st.lists(ids, min_size=1, max_size=3, unique=True))
def test_any_channel_count_instrument_list_and_subject_ids_round_trip(tmp_path, channels,
                                                                      instruments, subjects):
    c = small_corpus(channels, instruments, subjects)
    d = tmp_path / "h"
    save_corpus(c, d)
    back = load_corpus(d)
    assert back.channels == channels and back.instruments == instruments
    assert back.events == c.events
    for k, r in c.recordings.items():
        assert np.array_equal(back.recordings[k].signals, r.signals, equal_nan=True)


# ----------------------------------------------------------------------------- bad files by hand
@pytest.mark.parametrize("name", ["meta.json", "events.csv"])
def test_missing_file_is_named(tmp_path, name):
    d = write(tmp_path)
    (d / name).unlink()
    with pytest.raises(ValueError, match=f"{name}: missing file"):
        load_corpus(d)


def test_missing_meta_field_is_named(tmp_path):
    d = write(tmp_path)
    (d / "meta.json").write_text(json.dumps({"rate_hz": 20, "channels": CHANNELS}))
    with pytest.raises(ValueError, match="meta.json: field 'instruments': missing"):
        load_corpus(d)


def test_a_repeated_events_column_is_named(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    put(d / "events.csv", [r + ",keep" if i else r + ",label" for i, r in enumerate(ls)])
    assert "repeated column 'label'" in assert_error(d, "events.csv", 1)


def test_a_channel_name_with_whitespace_at_an_end_is_refused_as_the_csv_header_strips_it(
        tmp_path):
    corpus = small_corpus(channels=[" a.x", "b.y", "c.z"])  # saved, it could not be loaded
    with pytest.raises(ValueError, match="field 'channels': ' a.x' is not a valid name"):
        save_corpus(corpus, tmp_path / "c")
    assert not (tmp_path / "c").exists()


def test_missing_events_column(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    put(d / "events.csv", [",".join(r.split(",")[:5]) for r in ls])
    msg = assert_error(d, "events.csv", 1)
    assert "missing column 'instrument'" in msg


def test_missing_signals_key_column(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "signals.csv")
    put(d / "signals.csv", [r.split(",", 1)[1] for r in ls])
    assert "missing column 'subject'" in assert_error(d, "signals.csv", 1)


def test_channel_count_mismatch(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "signals.csv")
    put(d / "signals.csv", [r.rsplit(",", 1)[0] for r in ls])
    assert "channel count mismatch: 2 channel columns, meta.json lists 3" in \
        assert_error(d, "signals.csv", 1)


def test_channel_name_out_of_meta_order(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "signals.csv")
    ls[0] = "subject,trial,frame,b.y,a.x,c.z"
    put(d / "signals.csv", ls)
    assert "column 4 is 'b.y', expected channel 'a.x'" in assert_error(d, "signals.csv", 1)


def test_row_with_too_few_fields(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "signals.csv")
    ls[5] = ls[5].rsplit(",", 1)[0]
    put(d / "signals.csv", ls)
    assert "expected 6 fields" in assert_error(d, "signals.csv", 6)


@pytest.mark.parametrize("line", [2, 6])
def test_a_row_with_too_many_fields_is_an_error_not_a_dropped_column(tmp_path, line):
    d = write(tmp_path)
    ls = lines_of(d / "signals.csv")
    ls[line - 1] += ",99"
    put(d / "signals.csv", ls)
    assert "expected 6 fields" in assert_error(d, "signals.csv", line) and "got 7" in \
        assert_error(d, "signals.csv", line)


@pytest.mark.parametrize("name, line", [("meta.json", 1), ("events.csv", 3), ("signals.csv", 4)])
def test_a_file_that_is_not_utf8_names_the_file_and_line(tmp_path, name, line):
    d = write(tmp_path)
    raw = (d / name).read_bytes().split(b"\n")
    raw[line - 1] = raw[line - 1].replace(b"P", b"\xe9P", 1).replace(b"{", b'{"\xe9": 1, ', 1)
    (d / name).write_bytes(b"\n".join(raw))
    assert "not UTF-8" in assert_error(d, name, line)


def test_a_byte_order_mark_as_spreadsheets_write_it_is_read_as_utf8(tmp_path):
    d = write(tmp_path)
    for name in ("meta.json", "events.csv", "signals.csv"):
        (d / name).write_bytes(b"\xef\xbb\xbf" + (d / name).read_bytes())
    loaded, original = load_corpus(d), small_corpus()
    assert loaded.events == original.events and loaded.channels == original.channels
    assert all(np.array_equal(loaded.recordings[k].signals, r.signals, equal_nan=True)
               for k, r in original.recordings.items())


def test_frame_gap_names_line_and_field(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "signals.csv")
    del ls[10]  # frame 9 of P1/1 missing: line 11 now holds frame 10
    put(d / "signals.csv", ls)
    assert "expected 9" in assert_error(d, "signals.csv", 11, "frame")


def test_recording_not_starting_at_frame_0(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "signals.csv")
    del ls[1]
    put(d / "signals.csv", ls)
    assert_error(d, "signals.csv", 2, "frame")


def test_event_outside_the_signal(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    ls[2] = "P1,1,12,31,give,clamp"  # the recording has 30 frames
    put(d / "events.csv", ls)
    assert "outside the signal" in assert_error(d, "events.csv", 3, "end_frame")


def test_event_of_a_recording_without_signals(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    ls[2] = "P9,1,12,20,give,clamp"
    put(d / "events.csv", ls)
    assert "no signals for recording P9/1" in assert_error(d, "events.csv", 3)


def test_overlapping_events(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    ls[2] = "P1,1,9,20,give,clamp"  # keep event is [2, 10)
    put(d / "events.csv", ls)
    msg = assert_error(d, "events.csv", 3, "start_frame")
    assert "overlaps [2, 10) (" in msg and "line 2)" in msg


def test_unknown_label(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    ls[1] = "P1,1,2,10,hold,"
    put(d / "events.csv", ls)
    assert "'hold'" in assert_error(d, "events.csv", 2, "label")


def test_unknown_instrument(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    ls[2] = "P1,1,12,20,give,spoon"
    put(d / "events.csv", ls)
    assert "unknown instrument 'spoon'" in assert_error(d, "events.csv", 3, "instrument")


def test_keep_event_with_an_instrument(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    ls[1] = "P1,1,2,10,keep,knife"
    put(d / "events.csv", ls)
    assert_error(d, "events.csv", 2, "instrument")


def test_non_numeric_signal_value(tmp_path):
    d = write(tmp_path)
    set_fields(d / "signals.csv", 7, {4: "1.2.3"})
    assert "'1.2.3'" in assert_error(d, "signals.csv", 8, "b.y")


def test_non_integer_trial_in_signals(tmp_path):
    d = write(tmp_path)
    set_fields(d / "signals.csv", 3, {1: "1.5"})
    assert_error(d, "signals.csv", 4, "trial")


def test_non_integer_event_frame(tmp_path):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    ls[4] = "P1,2,12,twenty,give,knife"
    put(d / "events.csv", ls)
    assert_error(d, "events.csv", 5, "end_frame")


def test_infinite_signal_value(tmp_path):
    d = write(tmp_path)
    set_fields(d / "signals.csv", 2, {3: "inf"})
    assert_error(d, "signals.csv", 3, "a.x")


def test_invalid_json_names_the_line(tmp_path):
    d = write(tmp_path)
    (d / "meta.json").write_text('{\n "rate_hz": 20,\n "channels": [\n}')
    assert_error(d, "meta.json", 4)


def test_save_rejects_an_inconsistent_corpus():
    c = small_corpus()
    c.events.append(Event("P1", 1, 25, 40, "keep", None))
    with pytest.raises(ValueError, match="outside the signal"):
        c.validate()


# ----------------------------------------------------------------------------- bad files, generated
not_a_number = st.text(alphabet=string.ascii_letters + "#$%:;", min_size=1, max_size=5).filter(
    lambda s: s.lower() not in {"nan", "inf", "infinity"})


@pytest.mark.parametrize("token", ["1_000", "\u0661\u0662", "\uff11\uff12"])
def test_a_number_only_python_reads_is_named_as_the_fast_parser_refuses_it(tmp_path, token):
    d = write(tmp_path)
    set_fields(d / "signals.csv", 3, {4: token})  # 1_000, Arabic-Indic and full-width digits
    assert repr(token) in assert_error(d, "signals.csv", 4, "b.y")


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(row=st.integers(1, 120), col=st.integers(0, 2), token=not_a_number)
def test_generated_non_numeric_signal_names_line_and_channel(tmp_path, row, col, token):
    d = write(tmp_path)
    set_fields(d / "signals.csv", row, {3 + col: token})
    assert_error(d, "signals.csv", row + 1, CHANNELS[col])


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(row=st.integers(1, 8), label=st.text(alphabet=string.ascii_letters, min_size=1,
                                            max_size=6).filter(lambda s: s not in ("give", "keep")))
def test_generated_unknown_label_names_line(tmp_path, row, label):
    d = write(tmp_path)
    set_fields(d / "events.csv", row, {4: label, 5: ""})
    assert_error(d, "events.csv", row + 1, "label")


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(row=st.integers(2, 120))
def test_generated_frame_gap_names_the_line_after_the_gap(tmp_path, row):
    d = write(tmp_path)
    ls = lines_of(d / "signals.csv")
    subject, trial, frame = ls[row].split(",")[:3]
    if frame == "0":  # deleting a recording's first row makes the next row start at frame 1
        expect_line = row
    else:
        nxt = ls[row + 1].split(",") if row + 1 < len(ls) else None
        expect_line = row if nxt and nxt[:2] == [subject, trial] else None
    del ls[row]
    put(d / "signals.csv", ls)
    if expect_line is None:  # the last frame of a recording removed: still a valid file
        assert load_corpus(d).recordings[(subject, int(trial))].n_frames == 29
    else:
        assert_error(d, "signals.csv", expect_line + 1, "frame")


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(start=st.integers(0, 28), length=st.integers(1, 10))
def test_generated_overlap_or_outside_event_is_reported_on_its_line(tmp_path, start, length):
    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    ls.append(f"P2,2,{start},{start + length},keep,")
    put(d / "events.csv", ls)
    end = start + length
    overlaps = (start < 10 and end > 2) or (start < 20 and end > 12)
    if overlaps or end > 30:
        assert_error(d, "events.csv", len(ls), "start_frame" if overlaps else "end_frame")
    else:
        assert len(load_corpus(d).events) == 9


# ----------------------------------------------------------------------------- command line
def test_cli_make_refuses_to_overwrite_a_corpus_unless_forced(tmp_path, capsys):
    from ornurse.cli import main

    d = tmp_path / "recorded"
    d.mkdir()
    (d / "events.csv").write_text("subject,trial,start_frame,end_frame,label,instrument\n")
    assert main(["corpus", "make", str(d), "--subjects", "2", "--trials", "1"]) == 2
    assert "already holds a corpus (events.csv); pass --force" in capsys.readouterr().err
    assert (d / "events.csv").read_text().count("\n") == 1 and not (d / "meta.json").exists()
    assert main(["corpus", "make", str(d), "--subjects", "2", "--trials", "1", "--force"]) == 0
    assert load_corpus(d).subjects == ["S01", "S02"]


def test_cli_make_check_plot_round_trip(tmp_path, capsys):
    from ornurse.cli import main

    d = tmp_path / "syn"
    assert main(["corpus", "make", str(d), "--subjects", "2", "--trials", "1", "--seed", "4"]) == 0
    assert main(["corpus", "check", str(d)]) == 0
    out = capsys.readouterr().out
    assert f"{d}: OK" in out and "2 subjects, 2 recordings" in out
    png = tmp_path / "t.png"
    assert main(["corpus", "plot", str(d), "--subject", "S01", "--trial", "1", "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    c = load_corpus(d)
    assert len(c.channels) == 50 and c.subjects == ["S01", "S02"]
    capsys.readouterr()
    assert main(["corpus", "features", str(d), "--m", "3"]) == 0
    table = capsys.readouterr().out.strip().splitlines()
    assert table[1].split() == ["Rank", "Feature", "Chi2"] and len(table) == 2 + 3
    chi2 = [float(row.split()[-1]) for row in table[2:]]
    assert chi2 == sorted(chi2, reverse=True) and chi2[0] > 0


def test_cli_check_reports_a_bad_file_as_one_error_line(tmp_path, capsys):
    from ornurse.cli import main

    d = write(tmp_path)
    ls = lines_of(d / "events.csv")
    ls[1] = "P1,1,2,10,hold,"
    put(d / "events.csv", ls)
    assert main(["corpus", "check", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "events.csv: line 2: field 'label'" in err[0]


def test_requests_corpus_is_the_inverse_of_instrument_sequences():
    from ttsnet.corpus import requests_corpus

    sequences = {("A", 1): ["scalpel", "forceps", "scalpel"], ("B", 2): ["needle"]}
    corpus = requests_corpus(sequences, ["scalpel", "forceps", "needle"])
    assert corpus.instrument_sequences() == sequences
    assert corpus.channels == [] and corpus.recordings == {} and corpus.subjects == ["A", "B"]


def test_a_corpus_with_a_numpy_rate_saves_as_a_plain_number(tmp_path):
    import dataclasses

    corpus = dataclasses.replace(requests_corpus({("S01", 1): ["a", "b"]}, ["a", "b"]),
                                 rate_hz=np.float32(50))
    save_corpus(corpus, tmp_path / "c")
    assert json.loads((tmp_path / "c" / "meta.json").read_text())["rate_hz"] == 50.0


@settings(max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(values=st.lists(st.floats(allow_nan=True, allow_infinity=False, width=64), min_size=6,
                       max_size=6))
def test_signals_round_trip_exactly_by_default(tmp_path, values):
    # before: 7 significant digits, so 123456789 came back as 123456800 and 23883 of the
    # synthetic surgeon's 146700 values of one trial moved by their last bit
    x = np.array(values + [123456789.0, 0.9662000000000001]).reshape(4, 2)
    corpus = Corpus(20.0, ["a", "b"], ["knife"], [Event("P1", 1, 0, 2, "keep", None)],
                    {("P1", 1): Recording("P1", 1, x)})
    save_corpus(corpus, tmp_path / "exact")
    back = load_corpus(tmp_path / "exact").recordings[("P1", 1)].signals
    assert np.array_equal(back, x, equal_nan=True)


def test_a_float_format_rounds_on_request_and_must_be_a_printf_float_format(tmp_path):
    x = np.array([[0.123456789]])
    corpus = Corpus(20.0, ["a"], ["knife"], [], {("P1", 1): Recording("P1", 1, x)})
    save_corpus(corpus, tmp_path / "small", float_format="%.3g")
    assert load_corpus(tmp_path / "small").recordings[("P1", 1)].signals[0, 0] == 0.123
    for bad in ("%d", "abc", "%x", 7):  # "%d" wrote 0.25 as 0; "abc" was a TypeError mid-file
        with pytest.raises(ValueError, match="float_format must be a printf float format"):
            save_corpus(corpus, tmp_path / "bad", float_format=bad)


def test_saving_a_corpus_without_recordings_removes_an_older_signals_file(tmp_path):
    d = write(tmp_path)
    without = small_corpus()
    without.recordings = {}
    save_corpus(without, d)  # before: the old signals.csv stayed and its recordings came back
    assert not (d / "signals.csv").exists()
    assert load_corpus(d).recordings == {}


@pytest.mark.parametrize("event, recording, message", [
    (Event("P1", 1, 2.9, 10, "keep", None), None, "'start_frame': expected a whole frame number"),
    (Event("P1", 1, 2, 10.5, "keep", None), None, "'end_frame': expected a whole frame number"),
    (Event("P1", 2**60 + 1, 2, 10, "keep", None), None, "'trial': expected an integer of at most"),
    (None, np.zeros((0, 1)), "signals have no frames"),
    (None, np.zeros((30, 1), complex), "signals must be real numbers, got dtype complex128"),
])
def test_save_refuses_what_it_could_not_write_or_read_back(tmp_path, event, recording, message):
    # before: 2.9 was written as 2, a trial of 2**60 + 1 saved but never loaded, a recording of
    # no frames vanished on reload, complex signals failed inside numpy
    signals = np.zeros((30, 1)) if recording is None else recording
    key = (event.subject, event.trial) if event is not None else ("P1", 1)
    corpus = Corpus(20.0, ["a"], ["knife"], [event] if event is not None else [],
                    {key: Recording(key[0], key[1], signals)})
    with pytest.raises(ValueError, match=message):
        save_corpus(corpus, tmp_path / "c")


def test_a_rate_too_small_for_a_finite_duration_or_a_signals_folder_is_named(tmp_path):
    d = write(tmp_path)
    meta = json.loads((d / "meta.json").read_text())
    (d / "meta.json").write_text(json.dumps({**meta, "rate_hz": 5e-324}))
    with pytest.raises(ValueError, match=r"meta.json: field 'rate_hz': expected a positive number "
                                         r"of Hz in \[1e-06, 1e\+09\], got 5e-324"):
        load_corpus(d)
    (d / "meta.json").write_text(json.dumps(meta))
    (d / "signals.csv").unlink()
    (d / "signals.csv").mkdir()  # before: read as "no signals.csv"
    with pytest.raises(ValueError, match=r"signals.csv: not a file"):
        load_corpus(d)
