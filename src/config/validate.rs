//! Validation of parsed configs: ranges, references and uniqueness.

use super::{ConfigError, PedestalState, RigConfig, RunConfig, Source};
use std::collections::{HashMap, HashSet};

type R = Result<(), ConfigError>;

/// Largest accepted gravitational acceleration, m/s^2 (ten times Jupiter's
/// 24.8; a larger value is a unit error and makes the static deflection
/// diverge).
pub const MAX_GRAVITY: f64 = 100.0;
/// Largest accepted shaft speed magnitude, rpm: 1e6 rpm (16.7 kHz) is beyond
/// any rotor rig (turbochargers and dental drills run below 5e5 rpm) and
/// would need a far finer time step than the default to resolve one
/// revolution.
pub const MAX_RPM: f64 = 1e6;
/// Most solver steps in one run, (run_in + duration) / dt: the solver's
/// memory does not grow with the step count, its wall time does (about 2 h
/// at 1e5 steps/s); the default run takes 1.1e6.
pub const MAX_STEPS: f64 = 1e9;
/// Most ground-truth output rows in one run, duration / output.interval (a
/// 1e8-row CSV is about 20 GB; the default run writes 1e5).
pub const MAX_OUTPUT_ROWS: f64 = 1e8;
/// Most acquired samples in one run, summed over the analog channels
/// (sample_rate x duration each): 1e9 s16 codes are 2 GB of MCAP and 8 GB
/// as f64 in the analyzer; the default run acquires 7 x 102 400.
pub const MAX_DAQ_SAMPLES: f64 = 1e9;

fn positive(src: &Source, key: &str, v: f64, what: &str) -> R {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(src.invalid(key, format!("a positive {what}, found {v}")))
    }
}

fn non_negative(src: &Source, key: &str, v: f64, what: &str) -> R {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(src.invalid(key, format!("a non-negative {what}, found {v}")))
    }
}

/// A bearing's `to` field, parsed.
#[derive(Clone, Debug, PartialEq)]
pub enum BearingTarget {
    /// Fixed ground.
    Ground,
    /// Another rotor node (intershaft bearing).
    Node(u32),
    /// The bearing centre of a pedestal.
    Pedestal(String),
}

/// Parses `"ground"`, `"node:N"` or `"pedestal:NAME"`.
pub fn parse_target(s: &str) -> Option<BearingTarget> {
    let s = s.trim();
    if s == "ground" {
        return Some(BearingTarget::Ground);
    }
    if let Some(n) = s.strip_prefix("node:") {
        return n.trim().parse().ok().map(BearingTarget::Node);
    }
    if let Some(p) = s.strip_prefix("pedestal:") {
        let p = p.trim();
        if !p.is_empty() {
            return Some(BearingTarget::Pedestal(p.to_string()));
        }
    }
    None
}

pub(super) fn rig(rig: &RigConfig, src: &Source) -> R {
    if !(rig.gravity >= 0.0 && rig.gravity <= MAX_GRAVITY) {
        return Err(src.invalid(
            "gravity",
            format!(
                "a gravitational acceleration in [0, {MAX_GRAVITY}] m/s^2 (Earth 9.81; a larger value \
                 is a unit error), found {:e}",
                rig.gravity
            ),
        ));
    }
    let mut materials = HashSet::new();
    for (i, m) in rig.materials.iter().enumerate() {
        let k = |f: &str| format!("materials[{i}].{f}");
        if !materials.insert(m.name.as_str()) {
            return Err(src.invalid(
                &k("name"),
                format!("a unique material name; `{}` is defined twice", m.name),
            ));
        }
        positive(
            src,
            &k("youngs_modulus"),
            m.youngs_modulus,
            "Young's modulus (Pa)",
        )?;
        positive(src, &k("density"), m.density, "density (kg/m^3)")?;
        if !(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
            return Err(src.invalid(
                &k("poisson_ratio"),
                format!("a Poisson's ratio in (-1, 0.5), found {}", m.poisson_ratio),
            ));
        }
    }
    if rig.shafts.is_empty() {
        return Err(src.invalid("shafts", "at least one [[shafts]] table"));
    }
    let mut nodes: HashMap<u32, usize> = HashMap::new();
    let mut shaft_names = HashSet::new();
    for (s, sh) in rig.shafts.iter().enumerate() {
        let k = |f: &str| format!("shafts[{s}].{f}");
        if !shaft_names.insert(sh.name.as_str()) {
            return Err(src.invalid(
                &k("name"),
                format!("a unique shaft name; `{}` is defined twice", sh.name),
            ));
        }
        if !materials.contains(sh.material.as_str()) {
            return Err(src.invalid(
                &k("material"),
                format!("the name of a [[materials]] entry, found `{}`", sh.material),
            ));
        }
        if sh.nodes.len() < 2 {
            return Err(src.invalid(&k("nodes"), "at least two nodes per shaft"));
        }
        if sh.z.len() != sh.nodes.len() {
            return Err(src.invalid(
                &k("z"),
                format!(
                    "one axial position per node ({} nodes), found {}",
                    sh.nodes.len(),
                    sh.z.len()
                ),
            ));
        }
        for (j, &n) in sh.nodes.iter().enumerate() {
            if let Some(other) = nodes.insert(n, s) {
                let owner = &rig.shafts[other].name;
                return Err(src.invalid(
                    &format!("shafts[{s}].nodes[{j}]"),
                    format!("unique node numbers; node {n} already belongs to shaft `{owner}`"),
                ));
            }
        }
        for j in 0..sh.z.len() {
            if !sh.z[j].is_finite() {
                return Err(src.invalid(&format!("shafts[{s}].z[{j}]"), "a finite position (m)"));
            }
            if j > 0 && sh.z[j] <= sh.z[j - 1] {
                return Err(src.invalid(&format!("shafts[{s}].z[{j}]"), format!("positions strictly increasing along the shaft (element length must be positive): {} follows {}", sh.z[j], sh.z[j - 1])));
            }
        }
        positive(
            src,
            &k("outer_diameter"),
            sh.outer_diameter,
            "outer diameter (m)",
        )?;
        if !(sh.inner_diameter >= 0.0 && sh.inner_diameter < sh.outer_diameter) {
            return Err(src.invalid(
                &k("inner_diameter"),
                format!(
                    "an inner diameter in [0, outer_diameter), found {}",
                    sh.inner_diameter
                ),
            ));
        }
        non_negative(
            src,
            &k("damping_stiffness_factor"),
            sh.damping_stiffness_factor,
            "damping factor (s)",
        )?;
        for (q, sec) in sh.sections.iter().enumerate() {
            let k = |f: &str| format!("shafts[{s}].sections[{q}].{f}");
            let a = sh.nodes.iter().position(|&n| n == sec.from_node);
            let b = sh.nodes.iter().position(|&n| n == sec.to_node);
            let Some(a) = a else {
                return Err(src.invalid(
                    &k("from_node"),
                    format!("a node of shaft `{}`, found {}", sh.name, sec.from_node),
                ));
            };
            let Some(b) = b else {
                return Err(src.invalid(
                    &k("to_node"),
                    format!("a node of shaft `{}`, found {}", sh.name, sec.to_node),
                ));
            };
            if b <= a {
                return Err(src.invalid(&k("to_node"), "a node after from_node along the shaft"));
            }
            positive(
                src,
                &k("outer_diameter"),
                sec.outer_diameter,
                "outer diameter (m)",
            )?;
            if !(sec.inner_diameter >= 0.0 && sec.inner_diameter < sec.outer_diameter) {
                return Err(src.invalid(
                    &k("inner_diameter"),
                    "an inner diameter in [0, outer_diameter)",
                ));
            }
            if let Some(m) = &sec.material
                && !materials.contains(m.as_str())
            {
                return Err(src.invalid(
                    &k("material"),
                    format!("the name of a [[materials]] entry, found `{m}`"),
                ));
            }
        }
    }
    let node_exists = |key: &str, n: u32| -> R {
        if nodes.contains_key(&n) {
            Ok(())
        } else {
            Err(src.invalid(key, format!("a node defined by a shaft, found {n}")))
        }
    };
    for (i, d) in rig.disks.iter().enumerate() {
        let k = |f: &str| format!("disks[{i}].{f}");
        node_exists(&k("node"), d.node)?;
        positive(src, &k("mass"), d.mass, "mass (kg)")?;
        non_negative(
            src,
            &k("polar_inertia"),
            d.polar_inertia,
            "polar inertia (kg m^2)",
        )?;
        non_negative(
            src,
            &k("diametral_inertia"),
            d.diametral_inertia,
            "diametral inertia (kg m^2)",
        )?;
        non_negative(src, &k("unbalance"), d.unbalance, "unbalance (kg m)")?;
        if !d.unbalance_phase_deg.is_finite() {
            return Err(src.invalid(&k("unbalance_phase_deg"), "a finite angle in degrees"));
        }
    }
    let mut ped_names = HashSet::new();
    for (i, p) in rig.pedestals.iter().enumerate() {
        let k = |f: &str| format!("pedestals[{i}].{f}");
        if !ped_names.insert(p.name.as_str()) {
            return Err(src.invalid(
                &k("name"),
                format!("a unique pedestal name; `{}` is defined twice", p.name),
            ));
        }
        positive(src, &k("mass"), p.mass, "mass (kg)")?;
        positive(src, &k("inertia"), p.inertia, "moment of inertia (kg m^2)")?;
        positive(src, &k("width"), p.width, "edge-to-edge width L (m)")?;
        positive(
            src,
            &k("bearing_height"),
            p.bearing_height,
            "bearing height H (m)",
        )?;
        non_negative(
            src,
            &k("cg_height"),
            p.cg_height,
            "mass-centre height h (m)",
        )?;
        for (side, e) in [("edge_a", &p.edge_a), ("edge_b", &p.edge_b)] {
            let k = |f: &str| format!("pedestals[{i}].{side}.{f}");
            positive(
                src,
                &k("contact_stiffness"),
                e.contact_stiffness,
                "stiffness (N/m)",
            )?;
            positive(
                src,
                &k("bolt_stiffness"),
                e.bolt_stiffness,
                "stiffness (N/m)",
            )?;
            positive(
                src,
                &k("lateral_stiffness"),
                e.lateral_stiffness,
                "stiffness (N/m)",
            )?;
            non_negative(
                src,
                &k("lateral_damping"),
                e.lateral_damping,
                "damping (N s/m)",
            )?;
            non_negative(
                src,
                &k("vertical_damping"),
                e.vertical_damping,
                "damping (N s/m)",
            )?;
            non_negative(src, &k("preload"), e.preload, "preload (N)")?;
            if let Some(g) = e.gap {
                non_negative(src, &k("gap"), g, "bolt-cap gap delta (m)")?;
                let Some(c) = e.cap_stiffness else {
                    return Err(src.invalid(
                        &k("cap_stiffness"),
                        "a cap stiffness (N/m) when a gap is given",
                    ));
                };
                positive(src, &k("cap_stiffness"), c, "stiffness (N/m)")?;
            }
        }
        let l = &p.loosened;
        let k = |f: &str| format!("pedestals[{i}].loosened.{f}");
        positive(
            src,
            &k("bolt_stiffness"),
            l.bolt_stiffness,
            "stiffness (N/m)",
        )?;
        positive(src, &k("cap_stiffness"), l.cap_stiffness, "stiffness (N/m)")?;
        non_negative(src, &k("gap"), l.gap, "bolt-cap gap delta (m)")?;
        non_negative(src, &k("preload"), l.preload, "preload (N)")?;
        restitution(src, &k("restitution"), l.restitution)?;
    }
    let mut bearing_names = HashSet::new();
    for (i, b) in rig.bearings.iter().enumerate() {
        let k = |f: &str| format!("bearings[{i}].{f}");
        if !bearing_names.insert(b.name.as_str()) {
            return Err(src.invalid(
                &k("name"),
                format!("a unique bearing name; `{}` is defined twice", b.name),
            ));
        }
        node_exists(&k("node"), b.node)?;
        match parse_target(&b.to) {
            None => {
                return Err(src.invalid(
                    &k("to"),
                    format!(
                        "\"ground\", \"node:N\" or \"pedestal:NAME\", found \"{}\"",
                        b.to
                    ),
                ));
            }
            Some(BearingTarget::Node(n)) => {
                node_exists(&k("to"), n)?;
                if n == b.node {
                    return Err(src.invalid(&k("to"), "a node other than the bearing's own"));
                }
            }
            Some(BearingTarget::Pedestal(p)) => {
                if !ped_names.contains(p.as_str()) {
                    return Err(src.invalid(
                        &k("to"),
                        format!("the name of a [[pedestals]] entry, found `{p}`"),
                    ));
                }
            }
            Some(BearingTarget::Ground) => {}
        }
        positive(src, &k("kxx"), b.kxx, "stiffness (N/m)")?;
        positive(src, &k("kyy"), b.kyy, "stiffness (N/m)")?;
        for (f, v) in [
            ("kxy", b.kxy),
            ("kyx", b.kyx),
            ("cxy", b.cxy),
            ("cyx", b.cyx),
        ] {
            if !v.is_finite() {
                return Err(src.invalid(&k(f), "a finite number"));
            }
        }
        non_negative(src, &k("cxx"), b.cxx, "damping (N s/m)")?;
        non_negative(src, &k("cyy"), b.cyy, "damping (N s/m)")?;
        non_negative(src, &k("k_tilt"), b.k_tilt, "tilt stiffness (N m/rad)")?;
        b.defect_info().map_err(|(f, m)| src.invalid(&k(f), m))?;
    }
    for p in &rig.pedestals {
        let n = rig
            .bearings
            .iter()
            .filter(|b| parse_target(&b.to) == Some(BearingTarget::Pedestal(p.name.clone())))
            .count();
        if n == 0 {
            let i = rig
                .pedestals
                .iter()
                .position(|q| q.name == p.name)
                .unwrap_or(0);
            return Err(src.invalid(
                &format!("pedestals[{i}].name"),
                format!(
                    "a bearing with to = \"pedestal:{}\" carrying this pedestal",
                    p.name
                ),
            ));
        }
    }
    Ok(())
}

/// Largest `omega_rub dt` accepted, with `omega_rub = sqrt(k_r / m_disk)`:
/// the rub force is explicit (lagged by one step, see
/// `solver::rub`), stable for `omega_rub dt < 2` and accurate to a few
/// per cent of the contact frequency below this.
pub const RUB_OMEGA_DT_MAX: f64 = 0.2;

/// The disk a `[rub]` section names (a disk name or `node:N`): its index
/// in `rig.disks`.
pub fn rub_disk(rig: &RigConfig, disk: &str) -> Option<usize> {
    if let Some(n) = disk.strip_prefix("node:") {
        let id: u32 = n.trim().parse().ok()?;
        return rig.disks.iter().position(|d| d.node == id);
    }
    rig.disks.iter().position(|d| d.name == disk)
}

fn rub(src: &Source, rig: &RigConfig, r: &super::RubConfig, dt: f64) -> R {
    let Some(d) = rub_disk(rig, &r.disk) else {
        let names: Vec<String> = rig
            .disks
            .iter()
            .map(|d| format!("`{}` (node:{})", d.name, d.node))
            .collect();
        return Err(src.invalid(
            "rub.disk",
            format!(
                "a disk of the rig, by name or as \"node:N\" of a node carrying one ({}), found `{}`",
                names.join(", "),
                r.disk
            ),
        ));
    };
    non_negative(src, "rub.clearance", r.clearance, "radial clearance (m)")?;
    positive(
        src,
        "rub.contact_stiffness",
        r.contact_stiffness,
        "contact stiffness (N/m)",
    )?;
    if !(r.friction.is_finite() && (0.0..=1.0).contains(&r.friction)) {
        return Err(src.invalid(
            "rub.friction",
            format!(
                "a Coulomb friction coefficient in [0, 1], found {}",
                r.friction
            ),
        ));
    }
    for (k, v) in [("rub.offset_x", r.offset_x), ("rub.offset_y", r.offset_y)] {
        if !v.is_finite() {
            return Err(src.invalid(k, format!("a finite offset (m), found {v}")));
        }
    }
    positive(src, "rub.radius", r.radius, "disk radius (m)")?;
    let m = rig.disks[d].mass;
    let wdt = (r.contact_stiffness / m).sqrt() * dt;
    if r.enabled && wdt > RUB_OMEGA_DT_MAX {
        return Err(src.invalid(
            "rub.contact_stiffness",
            format!(
                "sqrt(k_r / m_disk) dt <= {RUB_OMEGA_DT_MAX} (the rub force is explicit, lagged by one step), found sqrt({:e} / {m}) x {:e} = {wdt:.3}; lower the stiffness below {:.3e} N/m or solver.dt",
                r.contact_stiffness,
                dt,
                m * (RUB_OMEGA_DT_MAX / dt).powi(2)
            ),
        ));
    }
    non_negative(src, "rub.casing_mass", r.casing_mass, "casing mass (kg)")?;
    non_negative(
        src,
        "rub.casing_stiffness",
        r.casing_stiffness,
        "casing support stiffness (N/m)",
    )?;
    non_negative(
        src,
        "rub.casing_damping",
        r.casing_damping,
        "casing support damping (N s/m)",
    )?;
    if r.casing_stiffness > 0.0 {
        if r.casing_mass <= 0.0 {
            return Err(src.invalid(
                "rub.casing_mass",
                format!(
                    "a positive casing mass (kg) with rub.casing_stiffness = {:e} (a moving ring needs its mass), found {}",
                    r.casing_stiffness, r.casing_mass
                ),
            ));
        }
        // the contact stiffness acts, lagged, on the casing's mass too
        let wdt = (r.contact_stiffness / r.casing_mass).sqrt() * dt;
        if r.enabled && wdt > RUB_OMEGA_DT_MAX {
            return Err(src.invalid(
                "rub.casing_mass",
                format!(
                    "sqrt(k_r / m_casing) dt <= {RUB_OMEGA_DT_MAX} (the rub force is explicit, lagged by one step), found sqrt({:e} / {}) x {:e} = {wdt:.3}; raise the casing mass above {:.3e} kg or lower rub.contact_stiffness",
                    r.contact_stiffness,
                    r.casing_mass,
                    dt,
                    r.contact_stiffness * (dt / RUB_OMEGA_DT_MAX).powi(2)
                ),
            ));
        }
    }
    Ok(())
}

fn restitution(src: &Source, key: &str, e: f64) -> R {
    if (0.0..=1.0).contains(&e) {
        Ok(())
    } else {
        Err(src.invalid(
            key,
            format!("a restitution coefficient e_s in [0, 1], found {e}"),
        ))
    }
}

pub(super) fn run(run: &RunConfig, rig: &RigConfig, src: &Source) -> R {
    if let Err(e) = run.start_time_ns() {
        return Err(src.invalid(
            "start_time",
            format!(
                "{} ({e}), found `{}`",
                super::timestamp::EXPECTED,
                run.start_time
            ),
        ));
    }
    for name in run.speeds.keys() {
        if !rig.shafts.iter().any(|s| &s.name == name) {
            return Err(src.invalid(
                &format!("speeds.{name}"),
                format!("a shaft name of the rig ({})", shaft_list(rig)),
            ));
        }
    }
    for (name, &v) in &run.speeds {
        rpm(src, &format!("speeds.{name}"), v)?;
    }
    for s in &rig.shafts {
        if !run.speeds.contains_key(&s.name) {
            return Err(src.invalid("speeds", format!("a speed (rpm) for shaft `{}`", s.name)));
        }
    }
    for (i, r) in run.speed_ramps.iter().enumerate() {
        let k = |f: &str| format!("speed_ramps[{i}].{f}");
        if !rig.shafts.iter().any(|s| s.name == r.shaft) {
            return Err(src.invalid(
                &k("shaft"),
                format!("a shaft name of the rig ({})", shaft_list(rig)),
            ));
        }
        non_negative(src, &k("start"), r.start, "time (s)")?;
        if !(r.end > r.start) {
            return Err(src.invalid(&k("end"), "a ramp end after its start"));
        }
        rpm(src, &k("to_rpm"), r.to_rpm)?;
    }
    if let Some(f) = &run.fault {
        if !rig.pedestals.iter().any(|p| p.name == f.pedestal) {
            return Err(src.invalid(
                "fault.pedestal",
                format!("the name of a pedestal of the rig, found `{}`", f.pedestal),
            ));
        }
        if f.state == PedestalState::Loose {
            if let Some(g) = f.gap {
                non_negative(src, "fault.gap", g, "bolt-cap gap delta (m)")?;
            }
            if let Some(v) = f.bolt_stiffness {
                positive(src, "fault.bolt_stiffness", v, "stiffness (N/m)")?;
            }
            if let Some(v) = f.cap_stiffness {
                positive(src, "fault.cap_stiffness", v, "stiffness (N/m)")?;
            }
            if let Some(v) = f.preload {
                non_negative(src, "fault.preload", v, "preload (N)")?;
            }
            if let Some(e) = f.restitution {
                restitution(src, "fault.restitution", e)?;
            }
        }
    }
    let s = &run.solver;
    positive(src, "solver.dt", s.dt, "time step (s)")?;
    positive(src, "solver.duration", s.duration, "duration (s)")?;
    non_negative(src, "solver.run_in", s.run_in, "run-in time (s)")?;
    positive(src, "solver.beta", s.beta, "Newmark beta")?;
    if !(s.gamma >= 0.5 && s.gamma.is_finite()) {
        return Err(src.invalid(
            "solver.gamma",
            format!(
                "Newmark gamma >= 1/2 (smaller values amplify), found {}",
                s.gamma
            ),
        ));
    }
    if s.beta < 0.25 * (s.gamma + 0.5).powi(2) - 1e-12 {
        return Err(src.invalid(
            "solver.beta",
            format!(
                "beta >= (gamma + 1/2)^2 / 4 = {} for unconditional stability, found {}",
                0.25 * (s.gamma + 0.5).powi(2),
                s.beta
            ),
        ));
    }
    if s.method == super::Method::Modal && !run.speed_ramps.is_empty() {
        return Err(src.invalid(
            "solver.method",
            format!(
                "\"newmark\" when the run has speed ramps (the modal method needs constant speeds; {} ramp(s) given)",
                run.speed_ramps.len()
            ),
        ));
    }
    if let Some(r) = &run.rub {
        rub(src, rig, r, s.dt)?;
        if r.enabled && s.method == super::Method::Modal {
            return Err(src.invalid(
                "solver.method",
                "\"newmark\" or \"auto\" when the run has a rub (the modal method's closed form cannot take the state-dependent rub force; `auto` runs Newmark)",
            ));
        }
    }
    if s.dt > 2e-5 && !rig.pedestals.is_empty() {
        return Err(src.invalid("solver.dt", format!("a time step of at most 2e-5 s: the seated pedestal's contact modes lie at 10 to 26 kHz and a longer step turns lift-off into numerical chatter, found {}", s.dt)));
    }
    non_negative(
        src,
        "solver.impact_velocity_min",
        s.impact_velocity_min,
        "speed (m/s)",
    )?;
    positive(
        src,
        "solver.divergence_limit",
        s.divergence_limit,
        "displacement (m)",
    )?;
    let o = &run.output;
    positive(src, "output.interval", o.interval, "output interval (s)")?;
    let steps = (s.run_in + s.duration) / s.dt;
    if !(steps <= MAX_STEPS) {
        // Blame a flag that took part, else the key that makes the count.
        let keys = ["solver.run_in", "solver.duration", "solver.dt"];
        let key = keys
            .into_iter()
            .find(|k| src.override_flag(k).is_some())
            .unwrap_or(if s.dt < 1e-7 {
                "solver.dt"
            } else if s.run_in > s.duration {
                "solver.run_in"
            } else {
                "solver.duration"
            });
        return Err(src.invalid(
            key,
            format!(
                "at most {MAX_STEPS:e} solver steps per run (about 2 h of wall time at 1e5 \
                 steps/s), found (run_in + duration) / dt = ({} + {}) / {:e} = {steps:.3e} steps; \
                 shorten the run or lengthen the step",
                s.run_in, s.duration, s.dt
            ),
        ));
    }
    let rows = s.duration / o.interval;
    if !(rows <= MAX_OUTPUT_ROWS) {
        return Err(src.invalid(
            "output.interval",
            format!(
                "at most {MAX_OUTPUT_ROWS:e} ground-truth output rows per run (a CSV of that \
                 many rows is about 20 GB), found duration / interval = {} / {:e} = {rows:.3e}",
                s.duration, o.interval
            ),
        ));
    }
    run.daq
        .check_limits()
        .map_err(|(k, m)| src.invalid(&k, m))?;
    if run.daq.enabled {
        let fs = |name: Option<&String>| {
            match name {
                Some(n) => run.daq.devices.iter().find(|d| &d.name == n),
                None => run.daq.devices.first(),
            }
            .map_or(0.0, |d| d.sample_rate)
        };
        let total: f64 = run
            .daq
            .sensors
            .iter()
            .map(|c| fs(c.device.as_ref()) * s.duration)
            .sum();
        if !(total <= MAX_DAQ_SAMPLES) {
            let key = if src.override_flag("solver.duration").is_some() {
                "solver.duration"
            } else {
                "daq"
            };
            return Err(src.invalid(
                key,
                format!(
                    "at most {MAX_DAQ_SAMPLES:e} acquired samples per run, summed over the {} \
                     channels (2 GB of codes in the file, 8 GB as f64 when analysed), found \
                     {total:.3e} for {} s of output",
                    run.daq.sensors.len(),
                    s.duration
                ),
            ));
        }
    }
    let ratio = o.interval / s.dt;
    if (ratio - ratio.round()).abs() > 1e-6 * ratio || ratio.round() < 1.0 {
        // A step from the command line is what breaks the file's interval.
        let key = if src.override_flag("solver.dt").is_some() {
            "solver.dt"
        } else {
            "output.interval"
        };
        return Err(src.invalid(
            key,
            format!(
                "output.interval a whole multiple of solver.dt = {} s, found {}",
                s.dt, o.interval
            ),
        ));
    }
    let all: HashSet<u32> = rig
        .shafts
        .iter()
        .flat_map(|s| s.nodes.iter().copied())
        .collect();
    for (i, n) in o.nodes.iter().enumerate() {
        if !all.contains(n) {
            return Err(src.invalid(
                &format!("output.nodes[{i}]"),
                format!("a node defined by a shaft, found {n}"),
            ));
        }
    }
    Ok(())
}

fn rpm(src: &Source, key: &str, v: f64) -> R {
    if v.is_finite() && v.abs() <= MAX_RPM {
        Ok(())
    } else {
        Err(src.invalid(
            key,
            format!(
                "a speed within +-{MAX_RPM:e} rpm (1e6 rpm, 16.7 kHz, is beyond any rotor rig and \
                 the time step could not resolve a revolution), found {v:e}"
            ),
        ))
    }
}

fn shaft_list(rig: &RigConfig) -> String {
    rig.shafts
        .iter()
        .map(|s| s.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}
