"""Integrity on load: a recording that is damaged, truncated, empty, foreign or misnamed is an
error naming the file (``RecordingError``, exit 2 on the CLI), never altered values.

One short real recording (``hsmc-mj run``, both formats) is made per module; every test
corrupts copies of it. References: the untouched file's own load, the digest recomputed
one-shot from the loaded arrays, and files written by the format libraries themselves (the
``mcap`` writer, a Rerun recording stream) for the foreign cases.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import SCENARIOS, hsmc_mj_command
from hsmc_mj.errors import RecordingError
from hsmc_mj.recorders.readback import load, read_meta
from hsmc_mj.recorders.meta import DIGEST_KEYS, RowsDigest, event_keys, event_ns, rerun_ns

ARRAYS = ("step", "t", "x", "u", "parts", "layers", "surfaces", "d", "body_pos", "body_quat")
ENV = dict(os.environ, CI="1", COLUMNS="200", NO_COLOR="1")
ENV.pop("DISPLAY", None)
ENV.pop("WAYLAND_DISPLAY", None)
#: a PNG's first bytes (signature and IHDR), as a foreign file
PNG = bytes.fromhex("89504e470d0a1a0a0000000d49484452000000010000000108060000001f15c489") + bytes(64)


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> dict[str, Path]:
    """A 0.5 s paper_fig3 run recorded by the real CLI: {"rrd": path, "mcap": path}."""
    out = tmp_path_factory.mktemp("rec")
    done = subprocess.run([*hsmc_mj_command(), "run", str(SCENARIOS / "paper_fig3.yaml"), "--set",
                           "timing.duration=0.5", "--out", str(out)], env=ENV, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode in (0, 1), done.stderr  # 1: the short run misses the paper's settling checks
    files = {p.suffix[1:]: p for p in out.iterdir()}
    assert set(files) == {"rrd", "mcap"}, files
    return files


@pytest.fixture(scope="module")
def reference(recording):
    return {fmt: load(path) for fmt, path in recording.items()}


def same_recording(a, b) -> bool:
    """Every value readback gives is identical (NaN equal to NaN)."""
    return (all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in ARRAYS)
            and a.meta == b.meta and a.scenario_yaml == b.scenario_yaml and a.events == b.events
            and a.body_names == b.body_names)


def flipped(src: Path, dst: Path, bit: int) -> Path:
    data = bytearray(src.read_bytes())
    data[bit // 8] ^= 1 << (bit % 8)
    dst.write_bytes(data)
    return dst


def flip_positions(size: int, count: int, seed: int) -> list[int]:
    """Bit positions spread over the whole file (one in each of ``count`` equal slices, at a
    random place in it) plus every byte of the first and last 48 (headers, footer, magic)."""
    rng = np.random.default_rng(seed)
    edges = np.linspace(0, size * 8, count + 1).astype(int)
    spread = [int(rng.integers(a, b)) for a, b in zip(edges[:-1], edges[1:])]
    ends = [8 * i + int(rng.integers(8)) for i in (*range(48), *range(size - 48, size))]
    return sorted(set(spread + ends))


# -- the digests ----------------------------------------------------------------------------------
def test_both_formats_store_the_same_digests_and_they_are_the_loaded_arrays(recording, reference):
    metas = {fmt: rec.meta for fmt, rec in reference.items()}
    for key in DIGEST_KEYS:
        assert len(metas["rrd"][key]) == 64 and metas["rrd"][key] == metas["mcap"][key], key
    for fmt, rec in reference.items():  # one-shot over what was loaded = the recorder's streamed digest
        one_shot = RowsDigest()
        one_shot.update(dict(step=rec.step, t_ns=rerun_ns(rec.t, rec.meta["digest_scheme"]), x=rec.x, u=rec.u, parts=rec.parts,
                             layers=rec.layers, surfaces=rec.surfaces, d=rec.d, body_pos=rec.body_pos,
                             body_quat=rec.body_quat))
        assert one_shot.rows == rec.step.size == 501  # 500 control steps and the end row
        keys = event_keys([(event_ns(t), level, text) for t, level, text in rec.events])
        assert one_shot.hexdigest(keys, rec.body_names) == rec.meta["digest"], fmt
        assert one_shot.hexdigest(keys) != rec.meta["digest"], fmt  # the bodies' names are sealed too


def test_the_digest_of_rows_streamed_in_batches_is_the_one_shot_digest(reference):
    rec = reference["mcap"]
    arrays = dict(step=rec.step, t_ns=rerun_ns(rec.t, rec.meta["digest_scheme"]), x=rec.x, u=rec.u, parts=rec.parts, layers=rec.layers,
                  surfaces=rec.surfaces, d=rec.d, body_pos=rec.body_pos, body_quat=rec.body_quat)
    digests = set()
    for cuts in ([], [1], [7, 256, 257, 499], list(range(1, 500, 3))):
        d = RowsDigest()
        for a, b in zip([0, *cuts], [*cuts, rec.step.size]):
            d.update({k: v[a:b] for k, v in arrays.items()})
        digests.add(d.hexdigest([]))
    assert len(digests) == 1
    empty = RowsDigest()  # a run stopped before its first row: empty arrays of any width
    empty.update({k: v[:0] for k, v in arrays.items()})
    assert empty.rows == 0 and empty.hexdigest([]) == RowsDigest().hexdigest([])
    # an optional signal (u_cmd with an actuator chain, y with sensors) counts only where the run has it
    plain = RowsDigest()
    plain.update(dict(arrays, u_cmd=None, y=None))
    assert plain.hexdigest([]) in digests
    with_cmd = {}
    for cuts in ([], [3, 400]):
        d = RowsDigest()
        for a, b in zip([0, *cuts], [*cuts, rec.step.size]):
            d.update({k: v[a:b] for k, v in dict(arrays, u_cmd=rec.u * 0.5).items()})
        with_cmd[tuple(cuts)] = d.hexdigest([])
    assert len(set(with_cmd.values())) == 1 and not set(with_cmd.values()) & digests
    altered = dict(arrays, x=arrays["x"].copy())
    altered["x"][250, 1] = np.nextafter(altered["x"][250, 1], np.inf)  # one ulp
    d = RowsDigest()
    d.update(altered)
    assert d.hexdigest([]) not in digests


# -- single-bit flips ---------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", ["mcap", "rrd"])
def test_no_single_bit_flip_loads_altered_values(recording, reference, fmt, tmp_path):
    """Each flip is an error naming the file, or loads every value identical (a bit no value
    depends on: in an .rrd, its stream header's version bytes, its footer (a manifest Rerun
    rebuilds by scanning when it is damaged), the geometry and blueprint, which readback does not
    give back). An MCAP has a CRC over every byte: there every flip is an error."""
    src = recording[fmt]
    positions = flip_positions(src.stat().st_size, 100, seed=11 if fmt == "rrd" else 12)
    errors, unchanged = 0, []
    for bit in positions:
        path = flipped(src, tmp_path / f"flip.{fmt}", bit)
        try:
            rec = load(path)
        except RecordingError as exc:
            assert str(path) in str(exc)
            errors += 1
            continue
        assert same_recording(rec, reference[fmt]), f"bit {bit} (byte {bit // 8}) altered the values silently"
        unchanged.append(bit // 8)
    if fmt == "mcap":
        assert not unchanged, unchanged
    else:  # most bits of an .rrd are values; the rest (header version, footer manifest, geometry) are not
        assert errors > len(positions) / 2, (errors, unchanged)


def record_in_process(folder: Path, duration: float = 0.2):
    """A short paper_fig3 run recorded in this process's recorder (and its writer process)."""
    from hsmc_mj.recorders import make_recorder
    from hsmc_mj.scenario.runner import prepare, run_setup

    setup, resolved = prepare(SCENARIOS / "paper_fig3.yaml", [f"timing.duration={duration}"])
    rec = make_recorder(setup, resolved, folder, ("rrd", "mcap"))
    return run_setup(setup, resolved), rec.paths


def test_an_outcome_altered_after_it_was_sealed_is_a_meta_digest_error(monkeypatch, tmp_path):
    """The recorders seal the outcome, then (here) its status is changed before it is stored: what
    a corrupted or edited field looks like. Both formats (the MCAP's CRCs are right: it was
    written so) are an error on load and on read_meta (``hsmc-mj runs``)."""
    from hsmc_mj.recorders import mcap_recorder, meta, rerun_recorder

    def tampered(info, digest, events):
        fields = meta.sealed_fields(info, digest, events)
        fields["status"] = "diverged" if fields["status"] == "completed" else "completed"
        return fields

    monkeypatch.setattr(rerun_recorder, "sealed_fields", tampered)
    monkeypatch.setattr(mcap_recorder, "sealed_fields", tampered)
    _, paths = record_in_process(tmp_path)
    assert sorted(p.suffix for p in paths) == [".mcap", ".rrd"]
    for path in paths:
        for reader in (load, read_meta):
            with pytest.raises(RecordingError, match="meta_digest mismatch") as err:
                reader(path)
            assert str(path) in str(err.value)


@pytest.mark.parametrize("alter", ["level", "time"])
def test_an_event_altered_after_it_was_sealed_is_a_digest_error(monkeypatch, tmp_path, alter):
    """The digest seals each event's time and level, not only its text: an .rrd (which has no
    checksum of its own) whose event was stored with another level or time is an error."""
    from hsmc_mj.recorders import rerun_recorder

    events_of = rerun_recorder.RrdSink._events

    def altered(rec, info, events):
        t, level, text = events[-1]
        last = (t, "WARN", text) if alter == "level" else (t + 1e-3, level, text)
        events_of(rec, info, [*events[:-1], last])

    monkeypatch.setattr(rerun_recorder.RrdSink, "_events", staticmethod(altered))
    monkeypatch.setenv("HSMC_MJ_RECORD_IN_PROCESS", "1")
    _, paths = record_in_process(tmp_path)
    rrd = next(p for p in paths if p.suffix == ".rrd")
    with pytest.raises(RecordingError, match="digest mismatch") as err:
        load(rrd)
    assert str(rrd) in str(err.value)


def test_no_flip_in_a_bodys_name_loads_an_altered_name(recording, reference, tmp_path):
    """The .rrd has no checksum of its own: a body's name in its entity paths (its poses'
    ``world/<name>``) is sealed by the digest, so a flip in any of its bytes, wherever the name
    is written, is an error or changes nothing readback gives back (a flip in one loaded the
    name altered, silently, before the digest sealed the names)."""
    src = recording["rrd"]
    data = src.read_bytes()
    # the name's first letters: Rerun's LZ4 keeps a name as a literal run up to where a match
    # of earlier bytes takes over ("world/lower_ro" then a back-reference)
    prefix = reference["rrd"].body_names[1].encode()[:5]
    places = [i for i in range(len(data)) if data.startswith(prefix, i)]
    assert places, "the body's name is not in the file"
    for at in places:
        for byte in range(at, at + len(prefix)):
            path = flipped(src, tmp_path / "name.rrd", 8 * byte + 1)
            try:
                rec = load(path)
            except RecordingError as exc:
                assert str(path) in str(exc)
                continue
            assert same_recording(rec, reference["rrd"]), f"byte {byte} altered the names silently: {rec.body_names}"


@pytest.mark.parametrize("scheme", ["2", "3"])
def test_a_recording_with_its_times_truncated_still_verifies(monkeypatch, tmp_path, scheme):
    """Digest schemes before "4" stored and sealed the times truncated to the nanosecond (a
    row at 2.094 s was at 2.093999999 s): such files verify and load with those times."""
    from hsmc_mj.recorders import meta

    monkeypatch.setattr(meta, "DIGEST_SCHEME", scheme)
    report, paths = record_in_process(tmp_path, duration=3)  # 2.094 s and others tell the schemes apart
    t = report.result.trajectory.t
    truncated = (t * 1e9).astype("timedelta64[ns]").view(np.int64)
    assert (truncated != np.rint(t * 1e9)).any()  # a run whose times the schemes tell apart
    for path in paths:
        rec = load(path)
        assert rec.meta["digest_scheme"] == scheme
        if path.suffix == ".rrd":
            np.testing.assert_array_equal(np.rint(rec.t * 1e9), truncated)


def test_a_recording_sealed_before_the_bodies_names_still_verifies(monkeypatch, tmp_path):
    """Digest scheme 2 (before the names were sealed) is verified as it was sealed."""
    from hsmc_mj.recorders import meta

    monkeypatch.setattr(meta, "DIGEST_SCHEME", "2")
    _, paths = record_in_process(tmp_path)
    for path in paths:
        rec = load(path)
        assert rec.meta["digest_scheme"] == "2" and rec.body_names == ["cart", "lower_rod", "upper_rod"]


@pytest.mark.parametrize("where", ["data section", "summary"])
def test_an_mcap_crc_mismatch_names_the_crc(recording, tmp_path, where):
    src = recording["mcap"]
    data = src.read_bytes()
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)[0]
    byte = 40 if where == "data section" else summary_start + 20
    bad = flipped(src, tmp_path / "crc.mcap", 8 * byte + 3)
    with pytest.raises(RecordingError, match=f"{where} CRC") as err:
        load(bad)
    assert str(bad) in str(err.value)
    if where == "summary":  # read_meta (hsmc-mj runs) checks the summary too
        with pytest.raises(RecordingError, match="summary CRC"):
            read_meta(bad)


# -- recordings from before the digests -----------------------------------------------------------
def test_recordings_without_digests_or_data_crc_still_load(monkeypatch, tmp_path):
    """What hsmc-mj wrote before: no digests in the outcome, no data section CRC in the MCAP."""
    from mcap.writer import Writer

    from hsmc_mj.recorders import mcap_recorder, rerun_recorder

    unsealed = lambda info, digest, events: info.fields()  # noqa: E731
    monkeypatch.setattr(rerun_recorder, "sealed_fields", unsealed)
    monkeypatch.setattr(rerun_recorder, "DIGEST_KEYS", ())
    monkeypatch.setattr(mcap_recorder, "sealed_fields", unsealed)
    monkeypatch.setattr(mcap_recorder, "Writer", lambda fh, **kw: Writer(fh, **{**kw, "enable_data_crcs": False}))
    report, paths = record_in_process(tmp_path)
    for path in paths:
        r = load(path)
        assert not set(DIGEST_KEYS) & set(r.meta)
        np.testing.assert_array_equal(r.x, report.result.trajectory.x)
        assert read_meta(path) == r.meta
    mcap = next(p for p in paths if p.suffix == ".mcap")
    data = mcap.read_bytes()
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)[0]
    assert struct.unpack_from("<BQI", data, summary_start - 13) == (0x0F, 4, 0)  # no data section CRC
    # a chunk's CRC is still checked: one flipped bit inside the first chunk's compressed data
    chunk_data_at = data.find(b"lz4") + 3 + 8
    bad = flipped(mcap, tmp_path / "old-flip.mcap", 8 * (chunk_data_at + 200) + 1)
    with pytest.raises(RecordingError):
        load(bad)


# -- damaged, empty, foreign and misnamed files -------------------------------------------------
def _foreign_mcap(path: Path) -> None:
    """A valid MCAP that hsmc-mj did not write (the mcap library's own writer)."""
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        schema = w.register_schema("x", "jsonschema", b"{}")
        channel = w.register_channel("/other", "json", schema)
        w.add_message(channel, 1, b'{"a": 1}', 1)
        w.add_metadata("someone.else", {"k": "v"})
        w.finish()


def _foreign_rrd(path: Path) -> None:
    """A valid .rrd that hsmc-mj did not write (a Rerun recording stream of another app)."""
    import rerun as rr

    rec = rr.RecordingStream("someone-else")
    rec.save(path)
    rec.log("points", rr.Points3D([[0, 0, 0]]))
    rec.log("meta/run", rr.AnyValues(note="not hsmc-mj"), static=True)
    rec.disconnect()


def hostile_files(recording, folder: Path) -> dict[str, Path]:
    """Every kind of bad file, named .rrd or .mcap."""
    rrd, mcap = recording["rrd"].read_bytes(), recording["mcap"].read_bytes()
    cases = {}

    def put(name: str, data: bytes) -> None:
        cases[name] = folder / name
        cases[name].write_bytes(data)

    for fmt, data in (("rrd", rrd), ("mcap", mcap)):
        put(f"empty.{fmt}", b"")
        put(f"half.{fmt}", data[: len(data) // 2])
        put(f"cut-100.{fmt}", data[:-100])
        put(f"cut-at-magic.{fmt}", data[:6])
        put(f"png.{fmt}", PNG)
        put(f"text.{fmt}", b"hello, this is a text file\n")
    put("misnamed-rrd.mcap", rrd)
    put("misnamed-mcap.rrd", mcap)
    _foreign_mcap(folder / "foreign.mcap")
    _foreign_rrd(folder / "foreign.rrd")
    cases["foreign.mcap"], cases["foreign.rrd"] = folder / "foreign.mcap", folder / "foreign.rrd"
    (folder / "a-folder.rrd").mkdir()
    cases["a-folder.rrd"] = folder / "a-folder.rrd"
    return cases


@pytest.fixture(scope="module")
def hostile(recording, tmp_path_factory):
    return hostile_files(recording, tmp_path_factory.mktemp("hostile"))


def test_every_hostile_file_is_a_recording_error_naming_it(hostile):
    assert len(hostile) == 17
    for name, path in hostile.items():
        for reader in (load, read_meta):
            with pytest.raises(RecordingError) as err:
                reader(path)
            message = str(err.value)
            assert str(path) in message and "\n" not in message, (name, message)
            assert err.value.exit_code == 2
    assert "rename it misnamed-rrd.rrd" in str(pytest.raises(RecordingError, load, hostile["misnamed-rrd.mcap"]).value)
    assert "empty file" in str(pytest.raises(RecordingError, load, hostile["empty.mcap"]).value)
    assert "not a recording of hsmc-mj" in str(pytest.raises(RecordingError, load, hostile["foreign.mcap"]).value)
    assert "not a recording of hsmc-mj" in str(pytest.raises(RecordingError, load, hostile["foreign.rrd"]).value)


def test_plot_replay_and_runs_refuse_every_hostile_file_with_exit_2(hostile, tmp_path):
    """Through the CLI's own code (typer's runner, in this process): one paragraph naming the
    file, exit 2, never an internal error; replay says it before it looks for a display."""
    from hsmc_mj.cli.app import app

    runner = CliRunner()
    for name, path in hostile.items():
        for command in (["plot", str(path), "--out", str(tmp_path)], ["replay", str(path)], ["runs", str(path)]):
            result = runner.invoke(app, command, env={"DISPLAY": "", "WAYLAND_DISPLAY": "", "COLUMNS": "200"})
            text = result.stdout + (result.stderr or "")
            assert result.exit_code == 2, (command, text)
            assert str(path) in " ".join(text.split()) or path.name in text, (command, text)
            assert "internal error" not in text and "Traceback" not in text and "no display" not in text
    assert not list(tmp_path.glob("*.png"))
    # the folder of them: every file a row marked unreadable, with its reason; the folder named
    # a-folder.rrd is not a file and is skipped
    folder = next(iter(hostile.values())).parent
    result = runner.invoke(app, ["runs", str(folder)], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.stdout
    reasons = [line for line in result.stdout.splitlines() if line.startswith("unreadable: ")]
    assert len(reasons) == len(hostile) - 1 and "a-folder.rrd" not in result.stdout
    assert result.stdout.count("unreadable") == 2 * len(reasons)  # the row's status and the reason


def test_runs_given_one_good_recording_lists_it(recording, reference):
    from hsmc_mj.cli.app import app

    for fmt, path in recording.items():
        result = CliRunner().invoke(app, ["runs", str(path)], env={"COLUMNS": "200"})
        assert result.exit_code == 0, result.stdout
        assert path.name in result.stdout and reference[fmt].meta["status"] in result.stdout


def test_the_real_cli_refuses_a_damaged_file_and_runs_skips_a_fifo(recording, tmp_path):
    folder = tmp_path / "recs"
    folder.mkdir()
    good = shutil.copy(recording["mcap"], folder)
    bad = folder / "damaged.rrd"
    bad.write_bytes(recording["rrd"].read_bytes()[:-5000])  # cut short: its outcome is gone
    os.mkfifo(folder / "pipe.rrd")  # nobody writes it: opening it to read would block
    (folder / "sub.mcap").mkdir()
    done = subprocess.run([*hsmc_mj_command(), "runs", str(folder)], env=ENV, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert Path(good).name in done.stdout and "pipe.rrd" not in done.stdout and "sub.mcap" not in done.stdout
    assert "unreadable" in done.stdout and f"unreadable: {bad}:" in " ".join(done.stdout.split())
    for command in (["replay", str(bad)], ["plot", str(bad)], ["replay", str(folder / "pipe.rrd")]):
        done = subprocess.run([*hsmc_mj_command(), *command], env=ENV, capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and str(bad if "pipe" not in command[1] else command[1]) in done.stderr, done
        assert "no display" not in done.stderr and "Traceback" not in done.stderr


def test_an_embedded_scenario_is_read_within_the_yaml_limits(reference):
    """A recording's scenario is input too: a billion-laughs document in it (a file forged
    with valid digests) is a RecordingError naming the file, read in bounded memory; the
    real one reads back as the scenario that ran."""
    import dataclasses

    rec = reference["mcap"]
    assert rec.resolved()["name"] == "paper_fig3"
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))
    forged = dataclasses.replace(rec, scenario_yaml=bomb)
    with pytest.raises(RecordingError) as err:
        forged.resolved()
    assert str(rec.path) in str(err.value) and "embedded scenario" in str(err.value)
