//! What `simulate`, `import`, `dataset` and `demo` print with `--json`:
//! one JSON object per command (schemas in `schemas/*.summary.schema.json`,
//! generated from these types by [`crate::schemas`]). Wall times are measured, so unlike the
//! recordings these objects differ between two identical runs.

use crate::config::LoadedRun;
use crate::dataset::runner::DatasetSummary;
use crate::import::ImportSummary;
use crate::model::Model;
use crate::pipeline::PipelineSummary;
use crate::report::Report;
use crate::solver::transient::RunSummary;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Version of the summary objects.
pub const SUMMARY_VERSION: u32 = 1;

/// `rotordaq simulate --json`.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[schemars(title = "rotordaq.SimulateSummary")]
pub struct SimulateSummary {
    /// Always [`SUMMARY_VERSION`].
    #[schemars(extend("const" = 1))]
    pub summary_version: u32,
    /// `simulate`.
    #[schemars(extend("const" = "simulate"))]
    pub command: String,
    /// Version and commit of the binary.
    pub rotordaq: String,
    /// The run's `case`.
    pub case: String,
    /// The run config used (a path, or `<embedded>/NAME`).
    pub config: String,
    /// The output file.
    pub out: String,
    /// `mcap`, or `csv` (the ground truth alone).
    pub format: String,
    /// Shaft speeds, rpm.
    pub speeds_rpm: BTreeMap<String, f64>,
    /// Degrees of freedom of the assembled model.
    pub dof: usize,
    /// Half-bandwidth of its matrices.
    pub half_bandwidth: usize,
    /// `newmark` or `modal`.
    pub method: String,
    /// Time step, s.
    pub dt_s: f64,
    /// Run-in discarded before the output, s.
    pub run_in_s: f64,
    /// Output duration, s.
    pub duration_s: f64,
    /// Solver steps, run-in included.
    pub steps: u64,
    /// Wall time of the simulation, s.
    pub wall_s: f64,
    /// Impacts with rebound, run-in included.
    pub impacts: u64,
    /// Of those, in the output.
    pub impacts_in_output: u64,
    /// Contact-state changes of the pedestal edges.
    pub regime_changes: u64,
    /// Per pedestal edge: largest lift and whether it lifted off.
    pub edges: Vec<EdgeSummary>,
    /// The MCAP file (`None` for CSV output).
    pub record: Option<RecordFigures>,
    /// Clipped samples per analog channel (only channels that clipped).
    pub clipped: BTreeMap<String, u64>,
    /// What the rotor-stator rub did in the output (absent without `[rub]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rub: Option<RubSummary>,
}

/// The ground truth of a run's rotor-stator rub, over the output.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RubSummary {
    /// Entries into contact (r > c).
    pub contacts: u64,
    /// Fraction of the solver steps that started in contact.
    pub contact_fraction: f64,
    /// Largest penetration r - c, m (negative: never touched, the closest
    /// approach was that far inside the clearance).
    pub max_penetration_m: f64,
}

impl From<&crate::solver::RubTruth> for RubSummary {
    fn from(t: &crate::solver::RubTruth) -> Self {
        RubSummary {
            contacts: t.contacts,
            contact_fraction: t.contact_fraction(),
            max_penetration_m: t.max_penetration,
        }
    }
}

/// One pedestal edge of a run.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct EdgeSummary {
    pub pedestal: String,
    /// `A` or `B`.
    pub side: String,
    /// Largest lift off its seat in the output, m.
    pub max_lift_m: f64,
    pub lifted_off: bool,
}

/// Counts of a written MCAP file.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RecordFigures {
    pub waveform_blocks: u64,
    pub samples: u64,
    pub json_messages: u64,
    /// Ground-truth blocks (`rotordaq.TruthBlock`).
    pub truth_blocks: u64,
    pub chunks: u32,
    /// File size, bytes.
    pub bytes: u64,
}

impl SimulateSummary {
    /// The summary of a run of `loaded` on `model` written to `out`
    /// (`pipeline`: the MCAP writer's summary, `None` for CSV output).
    pub fn new(
        loaded: &LoadedRun,
        model: &Model,
        run: &RunSummary,
        out: &Path,
        pipeline: Option<&PipelineSummary>,
    ) -> Self {
        let s = &loaded.run.solver;
        let edges = model
            .edges
            .iter()
            .enumerate()
            .map(|(e, edge)| EdgeSummary {
                pedestal: model.pedestals[edge.pedestal].name.clone(),
                side: format!("{:?}", edge.side),
                max_lift_m: run.max_lift[e],
                lifted_off: run.lifted_off[e],
            })
            .collect();
        SimulateSummary {
            summary_version: SUMMARY_VERSION,
            command: "simulate".into(),
            rotordaq: crate::version_long(),
            case: loaded.run.case.clone(),
            config: loaded.run_source.path.display().to_string(),
            out: out.display().to_string(),
            format: if pipeline.is_some() { "mcap" } else { "csv" }.into(),
            speeds_rpm: loaded
                .run
                .speeds
                .iter()
                .map(|(k, v)| (k.clone(), *v))
                .collect(),
            dof: model.ndof,
            half_bandwidth: model.half_bandwidth(),
            method: loaded.run.method().name().into(),
            dt_s: s.dt,
            run_in_s: s.run_in,
            duration_s: s.duration,
            steps: run.steps,
            wall_s: run.wall_time,
            impacts: run.impacts,
            impacts_in_output: run.impacts_in_output,
            regime_changes: run.stats.regime_changes,
            edges,
            record: pipeline.map(|p| RecordFigures {
                waveform_blocks: p.record.waveform_blocks,
                samples: p.record.samples,
                json_messages: p.record.json_messages,
                truth_blocks: p.record.truth_blocks,
                chunks: p.record.chunks,
                bytes: p.record.bytes,
            }),
            clipped: pipeline
                .map(|p| p.clipped.iter().filter(|c| c.1 > 0).cloned().collect())
                .unwrap_or_default(),
            rub: run.rub.as_ref().map(RubSummary::from),
        }
    }
}

/// `rotordaq import --json`.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[schemars(title = "rotordaq.ImportSummary")]
pub struct ImportJson {
    /// Always [`SUMMARY_VERSION`].
    #[schemars(extend("const" = 1))]
    pub summary_version: u32,
    /// `import`.
    #[schemars(extend("const" = "import"))]
    pub command: String,
    pub rotordaq: String,
    /// The recording read.
    pub input: String,
    /// Its format: csv, wav, npy, npz, mat, tdms.
    pub format: String,
    /// SHA-256 of the input, hex.
    pub sha256: String,
    /// The log written.
    pub out: String,
    /// Its size, bytes.
    pub bytes: u64,
    pub channels: Vec<ImportedChannelJson>,
    /// Keyphasor events written per shaft.
    pub keyphasor_events: BTreeMap<String, u64>,
    pub warnings: Vec<String>,
}

/// One imported channel.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ImportedChannelJson {
    /// Name in the log.
    pub name: String,
    /// Name in the file.
    pub source: String,
    /// proximity, accelerometer, velocity, keyphasor, generic, ...
    pub kind: String,
    pub unit: String,
    pub sample_rate_hz: f64,
    pub samples: u64,
    /// Stored sample format (`s16le`, `s32le`, `f32le`, `f64le`).
    pub format: String,
}

impl ImportJson {
    /// The summary of importing `input` into `out`.
    pub fn new(input: &Path, out: &Path, s: &ImportSummary) -> Self {
        ImportJson {
            summary_version: SUMMARY_VERSION,
            command: "import".into(),
            rotordaq: crate::version_long(),
            input: input.display().to_string(),
            format: s.format.name().into(),
            sha256: s.sha256.clone(),
            out: out.display().to_string(),
            bytes: s.record.bytes,
            channels: s
                .channels
                .iter()
                .map(|c| ImportedChannelJson {
                    name: c.name.clone(),
                    source: c.source.clone(),
                    kind: c.kind.name().into(),
                    unit: c.unit.clone(),
                    sample_rate_hz: c.sample_rate_hz,
                    samples: c.samples,
                    format: c.format.clone(),
                })
                .collect(),
            keyphasor_events: s.keyphasor_events.clone(),
            warnings: s.warnings.clone(),
        }
    }
}

/// `rotordaq dataset --json`.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[schemars(title = "rotordaq.DatasetSummary")]
pub struct DatasetJson {
    /// Always [`SUMMARY_VERSION`].
    #[schemars(extend("const" = 1))]
    pub summary_version: u32,
    /// `dataset`.
    #[schemars(extend("const" = "dataset"))]
    pub command: String,
    pub rotordaq: String,
    /// The dataset directory.
    pub dir: String,
    /// Runs in the whole sweep.
    pub total: usize,
    /// Runs of this shard (all runs without `--shard`).
    pub planned: usize,
    /// `K/N` with `--shard`.
    pub shard: Option<String>,
    /// Runs simulated now.
    pub ran: usize,
    /// Runs already finished and verified, not redone.
    pub skipped: usize,
    /// Rows redone (file missing, checksum or config mismatch).
    pub redone: usize,
    /// Failed runs among this shard's rows.
    pub failed: usize,
    /// Wall time, s.
    pub wall_s: f64,
    /// Simulated seconds of the runs done now.
    pub simulated_s: f64,
    /// Rows per label (`failed` for failed runs).
    pub labels: BTreeMap<String, usize>,
    /// The failed runs: id and error.
    pub failures: Vec<FailedRun>,
    /// With `--features`: per label, runs where the analyzer found
    /// looseness and where it did not.
    pub analyzer: Option<BTreeMap<String, AnalyzerCounts>>,
    /// With `--features`: share of runs where the analyzer agrees with the
    /// label.
    pub analyzer_accuracy: Option<f64>,
    pub warnings: Vec<String>,
}

/// A failed run of a sweep.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct FailedRun {
    pub run_id: String,
    pub error: String,
}

/// The analyzer's verdicts on the runs of one label.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct AnalyzerCounts {
    pub looseness_found: usize,
    pub looseness_not_found: usize,
}

impl DatasetJson {
    /// The summary of a sweep into `dir` (`shard`: `K/N`).
    pub fn new(dir: &Path, shard: Option<String>, s: &DatasetSummary) -> Self {
        let mut labels = BTreeMap::new();
        for r in &s.rows {
            let k = if r.status == "ok" {
                r.label.as_str()
            } else {
                "failed"
            };
            *labels.entry(k.to_string()).or_insert(0usize) += 1;
        }
        DatasetJson {
            summary_version: SUMMARY_VERSION,
            command: "dataset".into(),
            rotordaq: crate::version_long(),
            dir: dir.display().to_string(),
            total: s.total,
            planned: s.planned,
            shard,
            ran: s.ran,
            skipped: s.skipped,
            redone: s.redone,
            failed: s.failed,
            wall_s: s.wall,
            simulated_s: s.simulated,
            labels,
            failures: s
                .rows
                .iter()
                .filter(|r| r.status != "ok")
                .map(|r| FailedRun {
                    run_id: r.run_id.clone(),
                    error: r.error.clone(),
                })
                .collect(),
            analyzer: s.confusion.as_ref().map(|c| {
                c.counts
                    .iter()
                    .map(|(l, &(yes, no))| {
                        (
                            l.clone(),
                            AnalyzerCounts {
                                looseness_found: yes,
                                looseness_not_found: no,
                            },
                        )
                    })
                    .collect()
            }),
            analyzer_accuracy: s.confusion.as_ref().map(|c| c.accuracy()),
            warnings: s.warnings.clone(),
        }
    }
}

/// `rotordaq demo --json`.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[schemars(title = "rotordaq.DemoSummary")]
pub struct DemoJson {
    /// Always [`SUMMARY_VERSION`].
    #[schemars(extend("const" = 1))]
    pub summary_version: u32,
    /// `demo`.
    #[schemars(extend("const" = "demo"))]
    pub command: String,
    pub rotordaq: String,
    /// The loose run, then the normal one.
    pub runs: Vec<DemoRun>,
}

/// One run of the demo.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct DemoRun {
    /// `loose` or `normal`: the pedestal simulated.
    pub state: String,
    pub mcap: String,
    pub html: String,
    /// Whether the analyzer declared pedestal looseness anywhere.
    pub looseness_found: bool,
    pub findings: Vec<FindingBrief>,
}

/// A finding without its evidence (that is in the HTML and in
/// `analyze --json`).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct FindingBrief {
    pub location: String,
    pub shaft: String,
    pub fault: String,
    pub severity: Option<String>,
    pub confidence: f64,
}

impl DemoRun {
    /// The run of `state` written to `mcap` and `html`, analysed as `report`.
    pub fn new(state: &str, mcap: &Path, html: &Path, report: &Report) -> Self {
        DemoRun {
            state: state.into(),
            mcap: mcap.display().to_string(),
            html: html.display().to_string(),
            looseness_found: report
                .diagnosis
                .iter()
                .any(|f| f.fault == "pedestal_looseness"),
            findings: report
                .diagnosis
                .iter()
                .map(|f| FindingBrief {
                    location: f.location.clone(),
                    shaft: f.shaft.clone(),
                    fault: f.fault.clone(),
                    severity: f.severity.clone(),
                    confidence: f.confidence,
                })
                .collect(),
        }
    }
}
