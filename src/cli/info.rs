//! `rotordaq info FILE.mcap`: what a log holds.

use rotordaq::recording::Recording;
use std::path::PathBuf;

/// Arguments of `info`.
#[derive(clap::Args)]
pub struct Args {
    /// The MCAP log.
    file: PathBuf,
    /// JSON instead of text, on stdout (a switch here, unlike the `--json
    /// [OUT]` of the other commands: `info --json FILE` reads FILE).
    #[arg(long)]
    json: bool,
}

/// Runs `info`. Returns whether warnings were raised (exit status 2).
pub fn run(args: Args) -> Result<bool, Box<dyn std::error::Error>> {
    let rec = Recording::open(&args.file)?;
    for w in &rec.warnings {
        eprintln!("warning: {}: {w}", args.file.display());
    }
    if args.json {
        let out = serde_json::json!({
            "file": args.file.display().to_string(),
            "bytes": rec.bytes,
            "warnings": rec.warnings,
            "truncated": rec.truncated,
            "incomplete": rec.incomplete,
            "waveforms": rec.waveforms,
            "topics": rec.topics,
            "metadata": rec.metadata.iter().map(|(k, v)| (k.clone(), v.keys().cloned().collect::<Vec<_>>())).collect::<std::collections::BTreeMap<_, _>>(),
            "attachments": rec.attachments.iter().map(|(n, m, d)| serde_json::json!({"name": n, "media_type": m, "bytes": d.len()})).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(!rec.warnings.is_empty());
    }
    print_text(&rec, &args);
    Ok(!rec.warnings.is_empty())
}

fn print_text(rec: &Recording, args: &Args) {
    println!("{}: {:.2} MB", args.file.display(), rec.bytes as f64 / 1e6);
    if let Some(run) = rec.metadata.get("run") {
        let get = |k: &str| run.get(k).map(String::as_str).unwrap_or("?");
        println!(
            "  run       {} ({}), simulated: {}, software {}",
            get("case"),
            get("fault_state"),
            get("simulated"),
            get("software_version")
        );
    }
    if rec.start_time_ns != 0 {
        println!(
            "  start     {} (times below are s from it)",
            rotordaq::config::timestamp::format_rfc3339_utc(rec.start_time_ns)
        );
    }
    if !rec.waveforms.is_empty() {
        println!("  waveforms");
        println!(
            "    {:<22} {:<28} {:>8} {:>10} {:>10} {:>9} {:>7}",
            "channel", "topic", "unit", "rate (Hz)", "samples", "dur (s)", "blocks"
        );
        for w in &rec.waveforms {
            println!(
                "    {:<22} {:<28} {:>8} {:>10.1} {:>10} {:>9.3} {:>7}",
                w.name,
                w.topic,
                w.unit,
                w.sample_rate(),
                w.samples,
                w.duration(),
                w.blocks
            );
        }
    }
    println!("  topics");
    for t in &rec.topics {
        println!(
            "    {:<36} {:<26} {:<9} {:>8} msgs  {:.3} .. {:.3} s",
            t.topic, t.schema, t.encoding, t.messages, t.first_time, t.last_time
        );
    }
    for (name, entries) in &rec.metadata {
        let keys: Vec<&str> = entries.keys().map(String::as_str).collect();
        println!("  metadata  {name}: {}", keys.join(", "));
    }
    for (name, media, data) in &rec.attachments {
        println!("  attached  {name} ({media}, {} bytes)", data.len());
    }
}
