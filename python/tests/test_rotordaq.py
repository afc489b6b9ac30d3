"""Tests of the Python package against the rotordaq command (the CLI is the
reference: the same config and seed must give the same numbers) and
against physics (the linear unbalance response, sample counts).

The CLI is ROTORDAQ_BIN, else target/release/rotordaq of the repository
(``cargo build --release`` at the root)."""

import json
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import rotordaq

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("ROTORDAQ_BIN", REPO / "target" / "release" / "rotordaq"))


def cli(*args, **kw):
    if not BIN.is_file():
        pytest.fail(f"{BIN}: no rotordaq binary (cargo build --release, or set ROTORDAQ_BIN)")
    r = subprocess.run([str(BIN), "--quiet", *map(str, args)], capture_output=True, text=True, **kw)
    assert r.returncode == 0, f"rotordaq {' '.join(map(str, args))}: {r.stderr}"
    return r.stdout


def assert_same_log(a: rotordaq.Log, b: rotordaq.Log):
    assert list(a.channels) == list(b.channels)
    for name, ca in a.channels.items():
        cb = b.channels[name]
        assert (ca.unit, ca.sample_rate, ca.t0, ca.topic) == (cb.unit, cb.sample_rate, cb.t0, cb.topic)
        # bit for bit
        assert ca.values.dtype == np.float64
        assert ca.values.tobytes() == cb.values.tobytes(), name
        if ca.codes is None:
            assert cb.codes is None
        else:
            assert ca.codes.tobytes() == cb.codes.tobytes(), name
    ta, tb = a.truth, b.truth
    assert (ta is None) == (tb is None)
    if ta is not None:
        assert ta.time.tobytes() == tb.time.tobytes()
        assert sorted(ta.nodes) == sorted(tb.nodes)
        for n in ta.nodes:
            assert ta.nodes[n].x.tobytes() == tb.nodes[n].x.tobytes()
            assert ta.nodes[n].y.tobytes() == tb.nodes[n].y.tobytes()
        for p in ta.pedestals:
            for k in ("time", "zx", "zy", "theta"):
                assert getattr(ta.pedestals[p], k).tobytes() == getattr(tb.pedestals[p], k).tobytes()
        for p in ta.contacts:
            for k in ("time", "lift", "regime"):
                assert np.array_equal(getattr(ta.contacts[p], k), getattr(tb.contacts[p], k))
        for k, v in ta.impacts.items():
            assert np.array_equal(np.asarray(v), np.asarray(tb.impacts[k])), k
    for shaft, kp in a.keyphasors.items():
        assert kp["time"].tobytes() == b.keyphasors[shaft]["time"].tobytes()
    assert a.metadata == b.metadata


@pytest.fixture(scope="module")
def loose_cli(tmp_path_factory):
    """`rotordaq simulate` of the loose case 1, 0.3 s, seed 7 (impacts occur)."""
    out = tmp_path_factory.mktemp("cli") / "loose.mcap"
    cli("simulate", "--config", "paper_case1_loose.toml", "--duration", "0.3", "--seed", "7", "-o", out)
    return out


def test_simulate_equals_the_cli_recording_bit_for_bit(loose_cli, tmp_path):
    mine = rotordaq.simulate("paper_case1_loose.toml", duration=0.3, seed=7)
    theirs = rotordaq.read(loose_cli)
    assert_same_log(mine, theirs)
    # the truth is there and the pedestal did work loose in 0.3 s
    assert mine.truth is not None
    c = next(iter(mine.truth.contacts.values()))
    assert (c.regime != 0).any() and len(mine.truth.impacts["time"]) > 0
    assert mine.summary["command"] == "simulate" and mine.summary["duration_s"] == 0.3
    # out= keeps the same file the CLI writes (same bytes: same calls)
    kept = tmp_path / "kept.mcap"
    rotordaq.simulate("paper_case1_loose.toml", duration=0.3, seed=7, out=kept)
    assert kept.read_bytes() == loose_cli.read_bytes()
    # one thread (`--threads 1`) writes the same bytes as the recording thread
    one = tmp_path / "one.mcap"
    rotordaq.simulate("paper_case1_loose.toml", duration=0.3, seed=7, out=one, threads=1)
    assert one.read_bytes() == loose_cli.read_bytes()


def test_sample_counts_are_duration_times_rate():
    d = 0.25
    log = rotordaq.simulate(duration=d, seed=1, truth_interval=2e-4)
    assert len(log.channels) >= 5
    for c in log.channels.values():
        assert c.sample_rate == 10240.0
        assert len(c) == round(d * c.sample_rate), c.name
        assert c.values.dtype == np.float64
        # physical values are the codes scaled
        if c.codes is not None:
            assert c.codes.dtype == np.int16
            np.testing.assert_array_equal(c.values, c.codes * c.scale + c.offset)
    t = log.truth.time
    assert t[0] == 0.0 and abs(np.diff(t).mean() - 2e-4) < 1e-12
    assert abs(t[-1] - d) < 2e-4
    assert log.array(["prox13x", "prox13y"]).shape == (2, round(d * 10240))


def test_truth_matches_the_linear_unbalance_response():
    """Normal (tight) pedestal: the system is linear, so the truth's 1X
    lines of node 13 equal the steady-state response `rotordaq
    unbalance-response` computes by harmonic analysis: measured within 1e-5
    (x, y of nodes 13 and 14, both shafts' lines), asserted within 1e-4."""
    ref = json.loads(cli("unbalance-response", "--config", "paper_case1_normal.toml", "--json"))
    log = rotordaq.simulate("paper_case1_normal.toml", duration=0.5, seed=1)
    tr = log.truth
    t = tr.time
    freqs = {r["excited_by"]: r["frequency_hz"] for r in ref["responses"]}
    cols = [np.ones_like(t)]
    for f in freqs.values():
        cols += [np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)]
    A = np.stack(cols, axis=1)
    for node in (13, 14):
        for axis in ("x", "y"):
            sig = getattr(tr.nodes[node], axis)
            coef, *_ = np.linalg.lstsq(A, sig, rcond=None)
            for k, r in enumerate(ref["responses"]):
                amp = np.hypot(coef[1 + 2 * k], coef[2 + 2 * k])
                want = next(n for n in r["nodes"] if n["node"] == node)[f"{axis}_amplitude_m"]
                assert amp == pytest.approx(want, rel=1e-4), (node, axis, r["excited_by"], amp, want)


@pytest.mark.parametrize("name", ["paper_case1_loose.mcap", "paper_case1_normal.mcap"])
def test_analyze_equals_the_cli_json(name):
    path = REPO / "sample_logs" / name
    want = json.loads(cli("analyze", path, "--json"))
    got = rotordaq.analyze(path)
    assert got == want
    assert "diagnosis" in got and got["file"] == str(path)
    # options: the channel selection is the CLI's
    want = json.loads(cli("analyze", path, "--channels", "prox13x,prox13y", "--json"))
    assert rotordaq.analyze(path, channels=["prox13x", "prox13y"]) == want


def test_analyze_with_speeds_equals_the_cli(loose_cli):
    want = json.loads(cli("analyze", loose_cli, "--speed", "inner=4200rpm,outer=90hz", "--json"))
    got = rotordaq.analyze(loose_cli, speeds={"inner": 4200, "outer": "90hz"})
    assert got == want


def test_read_a_real_fixture_as_its_provenance_says():
    """CWRU normal excerpt (PROVENANCE.md): DE and FE, 12 kHz, samples
    12 000 .. 47 999 (36 000), unit g."""
    npz = REPO / "tests/fixtures/real/cwru_1797_normal_12k_excerpt.npz"
    log = rotordaq.read(npz, map=REPO / "configs/import/cwru_1797_normal_12k_excerpt.toml")
    assert log.imported_from == "npz"
    assert list(log.channels) == ["acc_de", "acc_fe"]
    raw = np.load(npz)
    for name, key in (("acc_de", "DE"), ("acc_fe", "FE")):
        c = log[name]
        assert c.sample_rate == 12000.0 and len(c) == 36000 and c.unit == "g"
        # float32 samples stored losslessly
        np.testing.assert_array_equal(c.values, raw[key].astype(np.float64).ravel())
    assert log.truth is None
    # without a mapping: the rate must be given for .npz
    with pytest.raises(rotordaq.Error):
        rotordaq.read(npz)
    with pytest.warns(rotordaq.RotordaqWarning, match="no mapping"):
        plain = rotordaq.read(npz, rate=12000)
    assert len(plain.channels) == 2 and all(len(c) == 36000 for c in plain.channels.values())


def test_config_forms_give_the_same_run(monkeypatch):
    a = rotordaq.simulate("paper_case1_normal", duration=0.05, seed=3, truth=False)
    b = rotordaq.simulate(REPO / "configs/paper_case1_normal.toml", duration=0.05, seed=3, truth=False)
    monkeypatch.chdir(REPO / "configs")
    text = (REPO / "configs/paper_case1_normal.toml").read_text()
    c = rotordaq.simulate(text, duration=0.05, seed=3, truth=False)
    for x in (b, c):
        for n in a.channels:
            assert a[n].values.tobytes() == x[n].values.tobytes()
    assert a.truth is None
    assert a.config == "<embedded>/paper_case1_normal.toml" and c.config == "<string>"
    # a different seed changes the noise, not the rate
    d = rotordaq.simulate("paper_case1_normal", duration=0.05, seed=4, truth=False)
    assert not np.array_equal(a["prox13x"].values, d["prox13x"].values)


def test_speeds_override_reaches_the_keyphasor():
    log = rotordaq.simulate(duration=0.3, seed=1, speeds={"inner": 3000}, truth=False, method="modal")
    assert log.summary["speeds_rpm"]["inner"] == 3000.0
    rpm = log.keyphasors["inner"]["speed_rpm"]
    assert len(rpm) >= 10 and np.allclose(rpm[1:], 3000.0, rtol=1e-3)
    # 50 Hz: once-per-rev times 20 ms apart
    assert np.allclose(np.diff(log.keyphasors["inner"]["time"]), 0.02, rtol=1e-3)


def test_errors_name_the_file_and_are_builtin_classes(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        rotordaq.read(tmp_path / "missing.mcap")
    assert isinstance(e.value, rotordaq.NotFoundError) and "missing.mcap" in str(e.value)
    with pytest.raises(rotordaq.NotFoundError, match="nosuch.toml"):
        rotordaq.simulate("nosuch.toml")
    with pytest.raises(FileNotFoundError, match="nosuch.mcap"):
        rotordaq.analyze(tmp_path / "nosuch.mcap")
    bad = tmp_path / "bad.mcap"
    bad.write_text("not a log")
    with pytest.raises(rotordaq.DataError, match="bad.mcap.*not an MCAP"):
        rotordaq.read(bad)
    with pytest.raises(ValueError) as e:
        rotordaq.simulate(duration=-1.0)
    assert isinstance(e.value, rotordaq.ConfigError) and "duration=" in str(e.value)
    with pytest.raises(rotordaq.ConfigError, match="speeds=.*no shaft `middle`"):
        rotordaq.simulate(speeds={"middle": 100})
    # a key the schema does not have: file and key named
    cfg = tmp_path / "run.toml"
    text = (REPO / "configs/paper_case1_normal.toml").read_text()
    cfg.write_text(text.replace('rig = "reference_rig.toml"', 'rig = "<embedded>/reference_rig.toml"') + "\nbogus_key = 1\n")
    with pytest.raises(rotordaq.ConfigError, match=r"run.toml.*bogus_key"):
        rotordaq.simulate(cfg)
    with pytest.raises(rotordaq.ConfigError, match="method="):
        rotordaq.simulate(method="euler")
    with pytest.raises(rotordaq.ConfigError, match="channel"):
        rotordaq.read(REPO / "sample_logs/paper_case1_normal.mcap", channels=["nope"])
    with pytest.raises(rotordaq.NotFoundError, match="nosweep.toml"):
        rotordaq.dataset(tmp_path / "nosweep.toml", tmp_path / "out")
    with pytest.raises(rotordaq.ConfigError, match="threads=-1"):
        rotordaq.simulate(threads=-1)
    # a sweep kept where the dataset writes its card is refused, untouched
    ds = tmp_path / "ds"
    ds.mkdir()
    inside = ds / "README.md"
    text = f'[sweep]\nbase = "{REPO / "configs/paper_case1_normal.toml"}"\nsamples = 1\n'
    inside.write_text(text)
    with pytest.raises(rotordaq.Error, match="README.md.*refusing to overwrite"):
        rotordaq.dataset(inside, ds)
    assert inside.read_text() == text and sorted(p.name for p in ds.iterdir()) == ["README.md"]


def test_gil_is_released_while_simulating():
    ticks = 0
    done = threading.Event()
    result = {}

    def work():
        result["log"] = rotordaq.simulate(duration=1.0, seed=1, truth=False)
        done.set()

    th = threading.Thread(target=work)
    t0 = time.perf_counter()
    th.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    th.join()
    wall = time.perf_counter() - t0
    assert len(result["log"]["prox13x"]) == 10240
    # the main thread ran all along (>= a third of the 1 ms ticks it could)
    assert wall > 0.05 and ticks > wall / 0.001 / 3, (ticks, wall)


def test_dataset_of_a_tiny_sweep(tmp_path):
    sweep = tmp_path / "tiny.toml"
    sweep.write_text(
        f"""[sweep]
name = "tiny"
base = "{REPO / 'configs/paper_case1_loose.toml'}"
seed = 5
samples = 1

[set]
"run.solver.duration" = 0.1
"run.solver.run_in" = 0.05

[[axis]]
name = "state"
key = "run.fault.state"
values = ["loose", "normal"]
"""
    )
    out = tmp_path / "ds"
    s = rotordaq.dataset(sweep, out, workers=1, windows=(0.05, 0.025))
    assert s["command"] == "dataset" and s["total"] == 2 and s["ran"] == 2 and s["failed"] == 0
    assert sum(s["labels"].values()) == 2
    rows = rotordaq.load_manifest(out)
    assert len(rows) == 2 and {r["status"] for r in rows} == {"ok"}
    states = {r["params"]["state"]: r for r in rows}
    assert set(states) == {"loose", "normal"}
    assert states["normal"]["label"] == "normal" and states["normal"]["lifted_off"] is False
    # the label counts of the summary are the manifest's
    want = {}
    for r in rows:
        want[r["label"]] = want.get(r["label"], 0) + 1
    assert s["labels"] == want
    # windows: (windows, channels, samples) float32 at 10240 S/s
    x, meta = rotordaq.load_windows(out, rows[0]["run_id"])
    assert x.dtype == np.float32 and x.shape[2] == round(0.05 * 10240)
    assert x.shape[0] == len(meta["windows"]) == 3 and x.shape[1] == len(meta["channels"])
    # the run's MCAP reads back with its truth, and the window is its samples
    run = rotordaq.read(out / rows[0]["path"])
    ch = meta["channels"][0]
    np.testing.assert_array_equal(x[1, 0], run[ch].values[256 : 256 + 512].astype(np.float32))
    # rerun: resumes, nothing redone
    again = rotordaq.dataset(sweep, out, workers=1, windows=(0.05, 0.025))
    assert again["ran"] == 0 and again["skipped"] == 2
    assert json.loads(cli("dataset", sweep, "-o", out, "--windows", "0.05,0.025", "--json"))["skipped"] == 2
