//! `rotordaq modes`, `campbell` and `unbalance-response`.

use super::common::{CliResult, apply_speeds, emit_json, load};
use rotordaq::config::LoadedRun;
use rotordaq::model::Model;
use rotordaq::solver::modal::{CampbellSweep, Mode, complex_modes};
use rotordaq::solver::{SpeedProfile, static_equilibrium, unbalance_response};
use std::path::PathBuf;

/// Arguments of `modes`.
#[derive(clap::Args)]
pub struct ModesArgs {
    /// Run config (TOML), or an embedded one by name when no such file exists
    /// (`rotordaq configs list`); default: the embedded paper case 1, loose.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Shaft speeds, SHAFT=SPEED (rpm, or `hz`), as a comma list or
    /// repeated: e.g. `--speed inner=4200rpm,outer=90hz`, `--speed inner=0`.
    #[arg(long = "speed", value_name = "SHAFT=SPEED[,...]")]
    speeds: Vec<String>,
    /// Number of modes to list.
    #[arg(long, default_value_t = 12)]
    count: usize,
    /// JSON instead of a table, to stdout or to the file OUT.
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
}

/// Arguments of `campbell`.
#[derive(clap::Args)]
pub struct CampbellArgs {
    /// Run config (TOML), or an embedded one by name when no such file exists
    /// (`rotordaq configs list`); default: the embedded paper case 1, loose.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Shaft whose speed is swept; the others keep their ratio to it.
    #[arg(long)]
    shaft: Option<String>,
    /// Shaft speeds, SHAFT=SPEED (rpm, or `hz`), as a comma list or
    /// repeated, as in `modes`: they set the ratios kept in the sweep.
    #[arg(long = "speed", value_name = "SHAFT=SPEED[,...]")]
    speeds: Vec<String>,
    /// Lowest speed of the swept shaft, rpm.
    #[arg(long, default_value_t = 0.0)]
    from: f64,
    /// Highest speed, rpm.
    #[arg(long, default_value_t = 10000.0)]
    to: f64,
    /// Number of speed points.
    #[arg(long, default_value_t = 21)]
    steps: usize,
    /// Number of mode branches.
    #[arg(long, default_value_t = 10)]
    count: usize,
    /// JSON output, to stdout or to the file OUT.
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-", conflicts_with = "csv")]
    json: Option<PathBuf>,
    /// CSV output.
    #[arg(long)]
    csv: bool,
    /// Also write the diagram as a self-contained HTML page (SVG plot and
    /// the critical speeds) to this file.
    #[arg(long)]
    html: Option<PathBuf>,
}

/// Arguments of `unbalance-response`.
#[derive(clap::Args)]
pub struct UnbalanceArgs {
    /// Run config (TOML), or an embedded one by name when no such file exists
    /// (`rotordaq configs list`); default: the embedded paper case 1, loose.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Shaft speeds, SHAFT=SPEED (rpm, or `hz`), as a comma list or
    /// repeated, as in `modes`.
    #[arg(long = "speed", value_name = "SHAFT=SPEED[,...]")]
    speeds: Vec<String>,
    /// JSON output, to stdout or to the file OUT.
    #[arg(long, value_name = "OUT", num_args = 0..=1, default_missing_value = "-")]
    json: Option<PathBuf>,
}

/// Modes of `loaded` linearized about static equilibrium at its speeds.
fn modes_of(loaded: &LoadedRun, model: &Model) -> Result<Vec<Mode>, Box<dyn std::error::Error>> {
    let eq = static_equilibrium(model)?;
    let k = model.stiffness_in(&eq.regimes);
    let omegas = SpeedProfile::from_run(&loaded.run, model).omegas(0.0);
    let c = model.damping_at(&omegas);
    Ok(complex_modes(&model.mass, &c, &k, &model.whirl_pairs())?)
}

fn speeds_text(loaded: &LoadedRun) -> String {
    let v: Vec<String> = loaded
        .run
        .speeds
        .iter()
        .map(|(k, v)| format!("{k} {v} rpm"))
        .collect();
    v.join(", ")
}

/// Runs `modes`.
pub fn modes(args: ModesArgs) -> CliResult {
    let mut loaded = load(&args.config)?;
    apply_speeds(&mut loaded, &args.speeds)?;
    let model = Model::build(&loaded.rig, loaded.run.fault.as_ref())?;
    let mut modes = modes_of(&loaded, &model)?;
    modes.truncate(args.count);
    if let Some(json_out) = &args.json {
        let out = serde_json::json!({
            "config": loaded.run_source.path.display().to_string(),
            "speeds_rpm": loaded.run.speeds,
            "linearized_about": "static equilibrium under gravity",
            "modes": modes.iter().map(|m| serde_json::json!({
                "frequency_hz": m.frequency_hz,
                "undamped_frequency_hz": m.undamped_frequency_hz,
                "damping_ratio": m.damping_ratio,
                "whirl": m.whirl,
                "eigenvalue": [m.eigenvalue.0, m.eigenvalue.1],
            })).collect::<Vec<_>>(),
        });
        emit_json(json_out, &serde_json::to_string_pretty(&out)?)?;
        return Ok(());
    }
    println!(
        "modes at {} (linearized about static equilibrium)",
        speeds_text(&loaded)
    );
    println!(
        "{:>4}  {:>12}  {:>12}  {:>10}  {:>8}",
        "#", "f_d (Hz)", "f_n (Hz)", "zeta", "whirl"
    );
    for (i, m) in modes.iter().enumerate() {
        println!(
            "{:>4}  {:>12.3}  {:>12.3}  {:>10.5}  {:>8}",
            i + 1,
            m.frequency_hz,
            m.undamped_frequency_hz,
            m.damping_ratio,
            format!("{:?}", m.whirl).to_lowercase()
        );
    }
    Ok(())
}

/// Runs `campbell`.
pub fn campbell(args: CampbellArgs) -> CliResult {
    let mut loaded = load(&args.config)?;
    apply_speeds(&mut loaded, &args.speeds)?;
    let model = Model::build(&loaded.rig, loaded.run.fault.as_ref())?;
    let reference = args
        .shaft
        .clone()
        .unwrap_or_else(|| model.shafts[0].clone());
    if !loaded.run.speeds.contains_key(&reference) {
        return Err(format!("--shaft `{reference}`: no such shaft").into());
    }
    if args.steps < 2 || !(args.to > args.from) {
        return Err("campbell: need --steps >= 2 and --to > --from".into());
    }
    let rpms: Vec<f64> = (0..args.steps)
        .map(|i| args.from + (args.to - args.from) * i as f64 / (args.steps - 1) as f64)
        .collect();
    let sweep = CampbellSweep::new(&model, &loaded.run, &reference, &rpms, args.count)
        .map_err(|e| e.to_string())?;
    if let Some(out) = &args.html {
        let page = rotordaq::report::campbell::campbell_html(&sweep, &loaded.rig.name);
        std::fs::write(out, page).map_err(|e| format!("{}: {e}", out.display()))?;
    }
    let (ratios, points) = (&sweep.ratios, &sweep.points);
    // 1X of each shaft against the forward branches
    let criticals = sweep.criticals_1x();
    if let Some(json_out) = &args.json {
        let out = serde_json::json!({
            "swept_shaft": reference,
            "speed_ratios": ratios.iter().map(|(k, r)| (k.clone(), *r)).collect::<std::collections::BTreeMap<_, _>>(),
            "points": points,
            "critical_speeds": criticals.iter().map(|(k, c)| (format!("1X {k}"), c)).collect::<std::collections::BTreeMap<_, _>>(),
        });
        emit_json(json_out, &serde_json::to_string(&out)?)?;
    } else {
        let nb = points.first().map(|p| p.modes.len()).unwrap_or(0);
        let mut head = format!("{reference}_rpm");
        for j in 0..nb {
            head.push_str(&format!(",mode{}_hz,mode{}_whirl", j + 1, j + 1));
        }
        if args.csv {
            println!("{head}");
        } else {
            println!(
                "Campbell diagram, {reference} swept, others at fixed ratio (CSV columns below)"
            );
            println!("{head}");
        }
        for p in points {
            let mut line = format!("{:.1}", p.speed_rpm);
            for m in &p.modes {
                line.push_str(&format!(
                    ",{:.4},{}",
                    m.frequency_hz,
                    format!("{:?}", m.whirl).to_lowercase()
                ));
            }
            println!("{line}");
        }
        if !args.csv {
            println!(
                "critical speeds (1X of a shaft crossing a forward branch; linear between the points above):"
            );
            for (k, cs) in &criticals {
                for c in cs {
                    println!(
                        "  1X {k}: {reference} {:.1} rpm ({k} {:.1} rpm), mode {} at {:.3} Hz",
                        c.swept_rpm,
                        c.exciting_rpm,
                        c.branch + 1,
                        c.frequency_hz
                    );
                }
            }
        }
    }
    Ok(())
}

/// Runs `unbalance-response`.
pub fn unbalance(args: UnbalanceArgs) -> CliResult {
    let mut loaded = load(&args.config)?;
    apply_speeds(&mut loaded, &args.speeds)?;
    let model = Model::build(&loaded.rig, loaded.run.fault.as_ref())?;
    let eq = static_equilibrium(&model)?;
    let k = model.stiffness_in(&eq.regimes);
    let speeds = SpeedProfile::from_run(&loaded.run, &model);
    let omegas = speeds.omegas(0.0);
    let resp = unbalance_response(&model, &k, &omegas)?;
    let polar = |(re, im): (f64, f64)| ((re * re + im * im).sqrt(), im.atan2(re).to_degrees());
    let mut shafts = Vec::new();
    for (s, u) in resp.iter().enumerate() {
        let nodes: Vec<_> = model
            .nodes
            .iter()
            .map(|n| {
                let (ax, px) = polar(u[n.dof]);
                let (ay, py) = polar(u[n.dof + 1]);
                serde_json::json!({"node": n.id, "x_amplitude_m": ax, "x_phase_deg": px,
                    "y_amplitude_m": ay, "y_phase_deg": py})
            })
            .collect();
        shafts.push(serde_json::json!({
            "excited_by": model.shafts[s],
            "speed_rpm": omegas[s] * 60.0 / (2.0 * std::f64::consts::PI),
            "frequency_hz": omegas[s] / (2.0 * std::f64::consts::PI),
            "nodes": nodes,
        }));
    }
    if let Some(json_out) = &args.json {
        let out = serde_json::json!({
            "convention": "x(t) = A cos(w t + phase); zero-to-peak amplitude, m; phase relative to the unbalance at t = 0",
            "responses": shafts,
        });
        emit_json(json_out, &serde_json::to_string_pretty(&out)?)?;
        return Ok(());
    }
    for sh in &shafts {
        println!(
            "unbalance of shaft {} at {:.1} rpm ({:.3} Hz): zero-to-peak amplitude and phase",
            sh["excited_by"].as_str().unwrap_or(""),
            sh["speed_rpm"].as_f64().unwrap_or(0.0),
            sh["frequency_hz"].as_f64().unwrap_or(0.0)
        );
        println!(
            "{:>5} {:>12} {:>9} {:>12} {:>9}",
            "node", "x (m)", "x (deg)", "y (m)", "y (deg)"
        );
        for n in sh["nodes"].as_array().into_iter().flatten() {
            println!(
                "{:>5} {:>12.4e} {:>9.2} {:>12.4e} {:>9.2}",
                n["node"],
                n["x_amplitude_m"].as_f64().unwrap_or(0.0),
                n["x_phase_deg"].as_f64().unwrap_or(0.0),
                n["y_amplitude_m"].as_f64().unwrap_or(0.0),
                n["y_phase_deg"].as_f64().unwrap_or(0.0)
            );
        }
    }
    Ok(())
}
