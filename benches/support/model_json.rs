//! The assembled model of a run config as JSON, for the dense NumPy
//! prototype (`benches/python/prototype.py`): everything the Newmark path
//! of rotordaq uses, read from the library's public API
//! (`LoadedRun::embedded`, `Model::build`). Shared by
//! `examples/export_model.rs` and `benches/case1.rs`.
//!
//! Layout (SI units; matrices as row lists, DOF order of the model):
//!
//! * `M`, `C` (shaft material, bearing and pedestal-joint damping, without
//!   gyroscopics), `G` (one matrix per shaft, per rad/s of its speed),
//!   `C_total` (`C + sum_s omega_s G_s`, what the solver uses at constant
//!   speeds), `K` (linear stiffness: everything but the edges' vertical
//!   laws), `gravity` (load vector, N);
//! * `unbalances`: `{dof, me, phase, shaft}`; the force at time t is
//!   `me w^2 (cos(phase + w t), sin(phase + w t))` on DOFs `dof`, `dof + 1`
//!   with `w = omega[shaft]` (constant speeds);
//! * `edges`: the lift `d = sum g_i u_i` as `lift: [[i, g_i], ...]`, the
//!   pedestal it belongs to, its lever about the pedestal's mass centre and
//!   its law: regimes contact (`d <= 0`), lifted (`0 <= d <= gap`) and
//!   capped (`d >= gap`) with stiffnesses `stiffness[regime]` and constant
//!   forces `constant[regime]` (force on the pedestal, up:
//!   `constant[r] - stiffness[r] d`), `gap` (null: none within reach) and
//!   `restitution` (null: a bolted edge that never bounces); values that
//!   are not finite (the capped regime without a cap) are null;
//! * `pedestals`: DOF of Zx (Zy, theta follow), mass, inertia, geometry;
//! * the run: `omega` (rad/s per shaft), `dt`, `gamma`, `beta`, `run_in`,
//!   `duration`, `impact_velocity_min`, `output_nodes`, `node_dof`;
//! * `reference`: rotordaq's own static equilibrium (`u`, regimes), for
//!   the prototype to check its own against.

use rotordaq::config::LoadedRun;
use rotordaq::linalg::Dense;
use rotordaq::model::{Model, Regime};
use rotordaq::solver::{SpeedProfile, static_equilibrium};
use serde_json::{Value, json};

fn matrix(a: &Dense) -> Value {
    let n = a.n();
    Value::Array(
        (0..n)
            .map(|i| Value::from((0..n).map(|j| a.get(i, j)).collect::<Vec<f64>>()))
            .collect(),
    )
}

fn finite(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// The model of the embedded run config `name` as JSON.
pub fn model_json(name: &str) -> Result<Value, String> {
    let loaded = LoadedRun::embedded(name).map_err(|e| e.to_string())?;
    let model = Model::build(&loaded.rig, loaded.run.fault.as_ref()).map_err(|e| e.to_string())?;
    let speeds = SpeedProfile::from_run(&loaded.run, &model);
    if !speeds.is_constant() {
        return Err(format!(
            "{name}: speed ramps; the prototype takes constant speeds"
        ));
    }
    let omega = speeds.omegas(0.0);
    let s = &loaded.run.solver;
    let regimes = [Regime::Contact, Regime::Lifted, Regime::Capped];
    let edges: Vec<Value> = model
        .edges
        .iter()
        .map(|e| {
            let ped = &model.pedestals[e.pedestal];
            json!({
                "pedestal": e.pedestal,
                "side": format!("{:?}", e.side),
                "lever": ped.geometry.edge_lever(e.side),
                "lift": e.lift.iter().map(|&(i, g)| json!([i, g])).collect::<Vec<_>>(),
                "regimes": ["contact", "lifted", "capped"],
                "stiffness": regimes.iter().map(|&r| e.law.stiffness(r)).collect::<Vec<_>>(),
                "constant": regimes.iter().map(|&r| e.law.constant(r)).collect::<Vec<_>>(),
                "gap": finite(e.law.gap),
                "preload": e.law.preload,
                "restitution": e.law.restitution,
            })
        })
        .collect();
    let pedestals: Vec<Value> = model
        .pedestals
        .iter()
        .map(|p| {
            json!({
                "name": p.name,
                "dof": p.geometry.dof,
                "mass": p.mass,
                "inertia": p.inertia,
                "width": p.geometry.width,
                "bearing_height": p.geometry.bearing_height,
                "cg_height": p.geometry.cg_height,
                "state": format!("{:?}", p.state),
            })
        })
        .collect();
    let unbalances: Vec<Value> = model
        .unbalances
        .iter()
        .map(|u| json!({"dof": u.dof, "me": u.me, "phase": u.phase, "shaft": u.shaft}))
        .collect();
    let eq = static_equilibrium(&model).map_err(|e| e.to_string())?;
    let node_dof: serde_json::Map<String, Value> = model
        .nodes
        .iter()
        .map(|n| (n.id.to_string(), json!(n.dof)))
        .collect();
    Ok(json!({
        "config": name,
        "case": loaded.run.case,
        "ndof": model.ndof,
        "dofs": model.dofs.iter().map(|d| d.to_string()).collect::<Vec<_>>(),
        "node_dof": node_dof,
        "shafts": model.shafts,
        "omega": omega,
        "dt": s.dt,
        "gamma": s.gamma,
        "beta": s.beta,
        "run_in": s.run_in,
        "duration": s.duration,
        "impact_velocity_min": s.impact_velocity_min,
        "divergence_limit": s.divergence_limit,
        "output_nodes": loaded.run.output.nodes,
        "M": matrix(&model.mass),
        "C": matrix(&model.damping),
        "G": model.gyroscopic.iter().map(matrix).collect::<Vec<_>>(),
        "C_total": matrix(&model.damping_at(&omega)),
        "K": matrix(&model.stiffness),
        "gravity": model.gravity,
        "unbalances": unbalances,
        "pedestals": pedestals,
        "edges": edges,
        "reference": {
            "static_u": eq.u,
            "static_regimes": eq.regimes.iter().map(|r| r.code()).collect::<Vec<_>>(),
        },
    }))
}

/// Writes `model_json(name)` to `path`.
pub fn write_model_json(name: &str, path: &std::path::Path) -> Result<(), String> {
    let v = model_json(name)?;
    let text = serde_json::to_string(&v).map_err(|e| e.to_string())?;
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}
