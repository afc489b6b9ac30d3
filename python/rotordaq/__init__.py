"""rotordaq: virtual DAQ and analyzer of a dual-rotor rig, from Python.

The same library as the ``rotordaq`` command, called in-process (the GIL is
released while it works):

- :func:`simulate`: run a config and get every DAQ channel and the ground
  truth as numpy arrays (what ``rotordaq simulate`` records, bit for bit);
- :func:`read`: any log the command reads (MCAP, or CSV, WAV, npy/npz, MAT,
  TDMS through ``rotordaq import``), in the same structure;
- :func:`analyze`: the report of ``rotordaq analyze --json`` as a dict;
- :func:`dataset`: ``rotordaq dataset``, returning its ``--json`` summary;
  :func:`load_manifest` and :func:`load_windows` read a dataset back.

Units are SI (m, m/s^2, s, rad) unless a channel says otherwise; arrays are
float64 (ADC codes int16). Errors are :class:`Error` subclasses that are also
the matching built-in (``FileNotFoundError``, ``OSError``, ``ValueError``,
``RuntimeError``). See docs/python.md.
"""

from __future__ import annotations

import json
import os
import warnings as _warnings
from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _rotordaq
from ._errors import (
    ConfigError,
    DataError,
    Error,
    FileError,
    NotFoundError,
    RotordaqWarning,
    SimulationError,
)

__version__: str = _rotordaq.VERSION
#: The git commit the library was built from (12 hex digits, or ``unknown``).
GIT_COMMIT: str = _rotordaq.GIT_COMMIT

#: Contact regime codes of :attr:`ContactTruth.regime`, by code.
REGIMES: Tuple[str, ...] = ("contact", "lifted", "capped")

PathLike = Union[str, "os.PathLike[str]"]
Speeds = Union[None, str, Mapping[str, Union[float, str]], Sequence[str]]

__all__ = [
    "simulate",
    "read",
    "analyze",
    "dataset",
    "dataset_merge",
    "load_manifest",
    "load_windows",
    "configs",
    "Log",
    "Channel",
    "Truth",
    "NodeTruth",
    "PedestalTruth",
    "ContactTruth",
    "REGIMES",
    "Error",
    "NotFoundError",
    "FileError",
    "ConfigError",
    "DataError",
    "SimulationError",
    "RotordaqWarning",
]


@dataclass
class Channel:
    """One waveform channel of a log, in its engineering unit."""

    name: str
    #: Unit of :attr:`values` (``m``, ``m/s^2``, ``V``, ...).
    unit: str
    #: Samples per second, Hz.
    sample_rate: float
    #: Sample interval, s (``1 / sample_rate``).
    dt: float
    #: Time of the first sample, s since the run start.
    t0: float
    #: Physical values, float64.
    values: np.ndarray
    #: The raw 16-bit ADC codes (int16) when the log stores codes, else None;
    #: ``values == codes * scale + offset``.
    codes: Optional[np.ndarray]
    scale: float
    offset: float
    #: MCAP topic, e.g. ``/daq/Dev1/prox13x``.
    topic: str
    #: Sample format in the log (``s16le``, ``f32le``, ``f64le``, ...).
    format: str

    @property
    def time(self) -> np.ndarray:
        """Sample times, s (``t0 + k dt``)."""
        return self.t0 + np.arange(len(self.values)) * self.dt

    def __len__(self) -> int:
        return len(self.values)


@dataclass
class NodeTruth:
    """Ground-truth displacement of one model node, m (at :attr:`Truth.time`)."""

    x: np.ndarray
    y: np.ndarray


@dataclass
class PedestalTruth:
    """Ground-truth rigid-body state of one pedestal."""

    time: np.ndarray
    #: Horizontal and vertical displacement, m.
    zx: np.ndarray
    zy: np.ndarray
    #: Rocking angle, rad.
    theta: np.ndarray


@dataclass
class ContactTruth:
    """Edge contact state of one pedestal: arrays of shape (samples, edges)."""

    #: Edge names, the columns (``A`` at x = -L/2, ``B`` at +L/2).
    edges: List[str]
    time: np.ndarray
    #: Edge lift, m, positive up.
    lift: np.ndarray
    #: Regime code (int8) into :data:`REGIMES`: 0 contact, 1 lifted, 2 capped.
    regime: np.ndarray


@dataclass
class Truth:
    """Simulation ground truth (not measured) of a log's ``/truth`` topics."""

    #: Times of the node samples, s since the run start.
    time: np.ndarray
    #: Node number -> displacement (the run's ``output.nodes``).
    nodes: Dict[int, NodeTruth]
    #: Pedestal name -> state.
    pedestals: Dict[str, PedestalTruth]
    #: Pedestal name -> edge contacts.
    contacts: Dict[str, ContactTruth]
    #: One entry per impact, as columns: ``time`` (s since the start of
    #: output), ``pedestal``, ``edge``, ``kind`` (``foundation``/``cap``),
    #: ``normal_velocity_before``, ``normal_velocity_after`` (m/s),
    #: ``impulse`` (N s), ``restitution`` (0: the edge seated). Pass it to
    #: ``pandas.DataFrame`` for a table.
    impacts: Dict[str, Any]


@dataclass
class Log:
    """A log read back: channels, ground truth, keyphasors and metadata."""

    path: str
    #: Channel name -> channel, in recording order.
    channels: Dict[str, Channel]
    #: The ground truth, or None when the log has none.
    truth: Optional[Truth]
    #: MCAP metadata records: name (``rig``, ``daq``, ``run``, ...) -> key -> value.
    metadata: Dict[str, Dict[str, str]]
    #: Shaft -> ``{"time": once-per-rev times (s), "speed_rpm": speeds}``.
    keyphasors: Dict[str, Dict[str, np.ndarray]]
    #: (name, media type, bytes) of the attachments (the configs simulated).
    attachments: List[Tuple[str, str, bytes]]
    warnings: List[str]
    #: The file has no footer (a run stopped early, or cut): what is present was read.
    truncated: bool
    start_time_ns: int
    #: The source format when the file was imported (``csv``, ``npz``, ...), None for MCAP.
    imported_from: Optional[str] = None
    #: :func:`simulate` only: the ``rotordaq simulate --json`` summary.
    summary: Optional[Dict[str, Any]] = None
    #: :func:`simulate` only: the run config's path (``<embedded>/NAME`` for a built-in one).
    config: Optional[str] = None

    def __getitem__(self, name: str) -> Channel:
        return self.channels[name]

    def array(self, names: Optional[Iterable[str]] = None) -> np.ndarray:
        """The channels ``names`` (default: all) stacked as a float64 array of
        shape (channels, samples); they must share rate and length."""
        chans = [self.channels[n] for n in (names if names is not None else self.channels)]
        if not chans:
            return np.zeros((0, 0))
        rates = {c.sample_rate for c in chans}
        lens = {len(c) for c in chans}
        if len(rates) > 1 or len(lens) > 1:
            raise ValueError(
                f"{self.path}: channels of different rates or lengths "
                f"({sorted(rates)} Hz, {sorted(lens)} samples); pass names of one rate"
            )
        return np.stack([c.values for c in chans])


def _log(d: Dict[str, Any]) -> Log:
    chans = {c["name"]: Channel(**c) for c in d["channels"]}
    t = d["truth"]
    truth = None
    if t is not None:
        truth = Truth(
            time=t["time"],
            nodes={int(k): NodeTruth(**v) for k, v in t["nodes"].items()},
            pedestals={k: PedestalTruth(**v) for k, v in t["pedestals"].items()},
            contacts={k: ContactTruth(**v) for k, v in t["contacts"].items()},
            impacts=t["impacts"],
        )
    for w in d["warnings"]:
        shown = w if not d["path"] or w.startswith(d["path"]) else f"{d['path']}: {w}"
        _warnings.warn(shown, RotordaqWarning, stacklevel=3)
    summary = d.get("summary_json")
    return Log(
        path=d["path"],
        channels=chans,
        truth=truth,
        metadata=d["metadata"],
        keyphasors=d["keyphasors"],
        attachments=d["attachments"],
        warnings=d["warnings"],
        truncated=d["truncated"],
        start_time_ns=d["start_time_ns"],
        imported_from=d["imported_from"],
        summary=json.loads(summary) if summary is not None else None,
        config=d.get("config"),
    )


def _speeds(speeds: Speeds, what: str) -> List[str]:
    """``{"inner": 4200, "outer": "90hz"}``, ``"inner=4200,outer=90hz"`` or a
    list of such strings -> the ``--speed`` texts."""
    if speeds is None:
        return []
    if isinstance(speeds, str):
        return [speeds]
    if isinstance(speeds, Mapping):
        return [",".join(f"{k}={v}" for k, v in speeds.items())]
    if isinstance(speeds, Sequence) and all(isinstance(s, str) for s in speeds):
        return list(speeds)
    raise ConfigError(
        f"{what}={speeds!r}: expected a dict such as {{'inner': 4200, 'outer': '90hz'}} "
        "(rpm, or a string with `hz`), or `inner=4200rpm,outer=90hz`"
    )


def _names(channels: Optional[Iterable[str]]) -> List[str]:
    if channels is None:
        return []
    if isinstance(channels, str):
        return [c.strip() for c in channels.split(",") if c.strip()]
    return list(channels)


def _threads(threads: int) -> int:
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise ConfigError(f"threads={threads!r}: expected a whole number >= 0 (0: every core)")
    return threads


def _opt_path(p: Optional[PathLike]) -> Optional[str]:
    return None if p is None else os.fspath(p)


def _config_arg(config: Union[None, PathLike]) -> Tuple[str, str]:
    if config is None:
        return ("default", "")
    if isinstance(config, os.PathLike):
        return ("path", os.fspath(config))
    if isinstance(config, str):
        if "\n" in config or "=" in config:
            return ("text", config)
        return ("arg", config)
    raise ConfigError(
        f"config={config!r}: expected None, a path, a TOML string or the name of an "
        "embedded config (rotordaq.configs())"
    )


def simulate(
    config: Union[None, PathLike] = None,
    *,
    duration: Optional[float] = None,
    seed: Optional[int] = None,
    speeds: Speeds = None,
    truth: bool = True,
    run_in: Optional[float] = None,
    dt: Optional[float] = None,
    method: Optional[str] = None,
    truth_interval: Optional[float] = None,
    channels: Optional[Iterable[str]] = None,
    out: Optional[PathLike] = None,
    threads: int = 0,
) -> Log:
    """Simulates a run and returns its recording (:class:`Log`).

    ``config``: None (the embedded paper case 1, loose, as ``rotordaq
    simulate``), a path, the name of an embedded config (``"paper_case1_normal"``;
    a file of that name wins, as ``--config``), or a TOML string (any text
    holding ``=`` or a newline; its ``rig`` is relative to the current
    directory, or ``"<embedded>/reference_rig.toml"``). The keyword arguments
    override the config as the command's flags do: ``duration``, ``run_in``,
    ``dt`` (s), ``seed``, ``method`` (``auto``/``modal``/``newmark``),
    ``speeds`` (``{"inner": 4200, "outer": "90hz"}``, rpm by default).
    ``truth=False`` leaves the ground truth out; ``truth_interval`` sets its
    sample interval (s). ``channels`` reads only those. ``out`` also keeps the
    MCAP there (else a temporary file is used and removed). ``threads``, as
    ``--threads``: 0 (every core) runs the acquisition and the recording on
    a thread of their own beside the solver, 1 keeps one thread; the data
    are the same for any number.

    The arrays equal, bit for bit, what ``rotordaq simulate`` records for the
    same config and seed; :attr:`Log.summary` is its ``--json`` summary.
    """
    kind, value = _config_arg(config)
    if method is not None and not isinstance(method, str):
        raise ConfigError(f"method={method!r}: expected 'auto', 'modal' or 'newmark'")
    d = _rotordaq.simulate(
        kind,
        value,
        duration=None if duration is None else float(duration),
        run_in=None if run_in is None else float(run_in),
        dt=None if dt is None else float(dt),
        seed=None if seed is None else int(seed),
        method=method,
        speeds=_speeds(speeds, "speeds"),
        truth=bool(truth),
        truth_interval=None if truth_interval is None else float(truth_interval),
        out=_opt_path(out),
        channels=_names(channels),
        threads=_threads(threads),
    )
    return _log(d)


def read(
    path: PathLike,
    *,
    channels: Optional[Iterable[str]] = None,
    truth: bool = True,
    format: Optional[str] = None,
    map: Optional[PathLike] = None,
    rate: Optional[float] = None,
    kind: Optional[str] = None,
    unit: Optional[str] = None,
) -> Log:
    """Reads a log: an MCAP file (from ``rotordaq simulate``, ``import`` or
    another writer of the layout), or a CSV, WAV, ``.npy``/``.npz``, MATLAB
    ``.mat`` or TDMS recording, imported as ``rotordaq import`` does (by
    extension, or ``format``; ``map``: a mapping TOML, ``rate``: Hz for
    files that state none, ``kind``/``unit`` for unmapped channels).

    ``channels`` reads only those (names or topics); ``truth=False`` skips
    the ground truth. Damaged chunks are skipped with a
    :class:`RotordaqWarning`, as the command does.
    """
    d = _rotordaq.read(
        os.fspath(path),
        channels=_names(channels),
        truth=bool(truth),
        format=format,
        map=_opt_path(map),
        rate=None if rate is None else float(rate),
        kind=kind,
        unit=unit,
    )
    return _log(d)


def analyze(
    path: PathLike,
    *,
    channels: Optional[Iterable[str]] = None,
    speeds: Speeds = None,
    config: Optional[PathLike] = None,
    baseline: Optional[PathLike] = None,
    threads: int = 0,
    slow_roll: Union[None, str, Tuple[float, float]] = None,
    format: Optional[str] = None,
    map: Optional[PathLike] = None,
    rate: Optional[float] = None,
    kind: Optional[str] = None,
    unit: Optional[str] = None,
) -> Dict[str, Any]:
    """The report of ``rotordaq analyze PATH --json`` as a dict (the same
    keys and values; schemas/report.schema.json).

    Options as the command's: ``channels`` (names), ``speeds`` (when the log
    has no keyphasors; ``{"inner": "70hz"}``), ``config`` (diagnosis TOML),
    ``baseline`` (a healthy log), ``threads`` (0: every core), ``slow_roll``
    (``(300, 600)`` rpm or ``"300-600"``). A file that is not MCAP is imported
    first (``format``, ``map``, ``rate``, ``kind``, ``unit`` as in :func:`read`).
    """
    if isinstance(slow_roll, tuple):
        slow_roll = f"{slow_roll[0]}-{slow_roll[1]}"
    text, warns = _rotordaq.analyze(
        os.fspath(path),
        channels=_names(channels),
        speeds=_speeds(speeds, "speeds"),
        config=_opt_path(config),
        baseline=_opt_path(baseline),
        threads=_threads(threads),
        slow_roll=slow_roll,
        format=format,
        map=_opt_path(map),
        rate=None if rate is None else float(rate),
        kind=kind,
        unit=unit,
    )
    for w in warns:
        _warnings.warn(f"{os.fspath(path)}: {w}", RotordaqWarning, stacklevel=2)
    return json.loads(text)


def dataset(
    sweep: PathLike,
    out_dir: PathLike,
    *,
    workers: Optional[int] = None,
    shard: Union[None, str, Tuple[int, int]] = None,
    features: bool = False,
    retry_failed: bool = False,
    windows: Union[None, float, str, Tuple[float, float]] = None,
    progress_every: float = 0.0,
) -> Dict[str, Any]:
    """Runs ``rotordaq dataset SWEEP -o OUT_DIR`` and returns its ``--json``
    summary (schemas/dataset.summary.schema.json) as a dict.

    ``sweep``: a sweep TOML, or the name of an embedded one. ``workers``
    (default: every core), ``shard`` (``(i, n)`` or ``"i/n"``), ``features``,
    ``retry_failed``, ``windows`` (length s, or ``(length, hop)``, or
    ``"0.1,0.05"``) as the command's flags. Rerunning resumes the directory.
    ``progress_every`` > 0 prints progress lines on stderr.
    """
    if isinstance(shard, tuple):
        shard = f"{shard[0]}/{shard[1]}"
    if isinstance(windows, tuple):
        windows = f"{windows[0]},{windows[1]}"
    elif isinstance(windows, (int, float)):
        windows = repr(float(windows))
    text, warns = _rotordaq.dataset(
        os.fspath(sweep),
        os.fspath(out_dir),
        jobs=workers,
        shard=shard,
        features=bool(features),
        retry_failed=bool(retry_failed),
        windows=windows,
        progress_every=float(progress_every),
    )
    for w in warns:
        _warnings.warn(w, RotordaqWarning, stacklevel=2)
    return json.loads(text)


def dataset_merge(dirs: Sequence[PathLike], out_dir: PathLike) -> Dict[str, Any]:
    """``rotordaq dataset merge DIRS -o OUT_DIR``: joins shard directories;
    returns ``{"total", "rows", "failed", "features"}``."""
    total, rows, failed, feats = _rotordaq.dataset_merge(
        [os.fspath(d) for d in dirs], os.fspath(out_dir)
    )
    return {"total": total, "rows": rows, "failed": failed, "features": feats}


def load_manifest(out_dir: PathLike) -> List[Dict[str, Any]]:
    """The rows of a dataset's ``manifest.jsonl`` (one dict per run, sorted by
    run id; see docs/datasets.md, "Manifest columns")."""
    p = os.path.join(os.fspath(out_dir), "manifest.jsonl")
    try:
        with open(p, encoding="utf-8") as f:
            lines = [ln for ln in f if ln.strip()]
    except FileNotFoundError as e:
        raise NotFoundError(f"{p}: cannot read: {e.strerror} (not a dataset directory?)") from None
    rows = []
    for k, ln in enumerate(lines, 1):
        try:
            rows.append(json.loads(ln))
        except json.JSONDecodeError as e:
            raise DataError(f"{p}:{k}: not JSON ({e.msg})") from None
    return sorted(rows, key=lambda r: r.get("run_id", ""))


def load_windows(out_dir: PathLike, run_id: str) -> Tuple[np.ndarray, Dict[str, Any]]:
    """The waveform windows of one run of a dataset made with ``windows=``:
    (float32 array of shape (windows, channels, samples), the run's
    ``windows/ID.json``: channels, units, rate and per-window labels)."""
    base = os.path.join(os.fspath(out_dir), "windows", run_id)
    try:
        x = np.load(base + ".npy")
        with open(base + ".json", encoding="utf-8") as f:
            meta = json.load(f)
    except FileNotFoundError as e:
        raise NotFoundError(
            f"{e.filename}: cannot read: {e.strerror} (a dataset made with windows=? run id?)"
        ) from None
    return x, meta


def configs() -> List[Dict[str, str]]:
    """The embedded configs: ``{"name", "kind", "description"}`` each (kind
    ``run``, ``rig``, ``sweep`` or ``diagnosis``)."""
    return [
        {"name": n, "kind": k, "description": d} for n, k, d in _rotordaq.configs()
    ]
