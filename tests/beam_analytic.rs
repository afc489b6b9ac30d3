//! Shaft model against closed-form beam theory.
//!
//! Every reference value is computed here from textbook formulas, never taken
//! from the code under test:
//! - Timoshenko (1921), Phil. Mag. 41: simply supported Timoshenko beam,
//!   frequency equation with shear and rotary inertia;
//! - Euler-Bernoulli simply supported beam, w_n = (n pi / L)^2 sqrt(EI / (rho A));
//! - Roark's Formulas for Stress and Strain (Young & Budynas, 7th ed., ch. 8):
//!   midspan deflection of a uniformly loaded simply supported beam, with the
//!   shear-deflection term;
//! - Friswell et al., *Dynamics of Rotating Machines* (2010), ch. 5:
//!   Timoshenko element stiffness; overhung rigid disk on a massless shaft,
//!   forward and backward whirl;
//! - Cowper (1966), J. Appl. Mech. 33: shear coefficient of a hollow
//!   circular section.

use std::f64::consts::PI;

use rotordaq::config::parse_rig;
use rotordaq::model::Model;
use rotordaq::model::timoshenko::Section;
use rotordaq::solver::modal::{Mode, Whirl, complex_modes};
use rotordaq::solver::static_equilibrium;

/// Steel: Young's modulus (Pa), Poisson's ratio, density (kg/m^3).
const E: f64 = 2.1e11;
const NU: f64 = 0.3;
const RHO: f64 = 7850.0;

/// Shear modulus G = E / (2 (1 + nu)).
fn shear_modulus() -> f64 {
    E / (2.0 * (1.0 + NU))
}

/// Cowper (1966) shear coefficient of a solid circular section.
fn cowper_solid(nu: f64) -> f64 {
    6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)
}

/// Area and second moment of area of a solid circular section of diameter d.
fn solid_section(d: f64) -> (f64, f64) {
    (PI * d * d / 4.0, PI * d.powi(4) / 64.0)
}

fn rel(got: f64, want: f64) -> f64 {
    (got - want).abs() / want.abs()
}

// ---------------------------------------------------------------- rig text

/// A uniform shaft of `elements` equal elements, nodes 1..=elements+1 from
/// z = 0 to z = `length`.
struct Shaft {
    length: f64,
    diameter: f64,
    elements: usize,
    density: f64,
}

impl Shaft {
    fn last_node(&self) -> u32 {
        self.elements as u32 + 1
    }
}

/// A bearing from `node` to ground, isotropic, undamped.
struct Support {
    node: u32,
    k: f64,
    k_tilt: f64,
}

/// A rigid disk.
struct Disk {
    node: u32,
    mass: f64,
    diametral: f64,
    polar: f64,
}

/// TOML of an undamped one-shaft steel rig.
fn rig_toml(shaft: &Shaft, supports: &[Support], disks: &[Disk], gravity: f64) -> String {
    let n = shaft.elements;
    let nodes: Vec<String> = (1..=n + 1).map(|i| i.to_string()).collect();
    let z: Vec<String> = (0..=n)
        .map(|i| format!("{:e}", shaft.length * i as f64 / n as f64))
        .collect();
    let mut t = format!(
        "name = \"analytic beam\"\ngravity = {gravity:e}\n\n\
         [[materials]]\nname = \"steel\"\nyoungs_modulus = {E:e}\n\
         poisson_ratio = {NU:e}\ndensity = {:e}\n\n\
         [[shafts]]\nname = \"shaft\"\nmaterial = \"steel\"\n\
         nodes = [{}]\nz = [{}]\nouter_diameter = {:e}\n\
         inner_diameter = 0.0\ndamping_stiffness_factor = 0.0\n",
        shaft.density,
        nodes.join(", "),
        z.join(", "),
        shaft.diameter,
    );
    for (i, s) in supports.iter().enumerate() {
        t += &format!(
            "\n[[bearings]]\nname = \"support {i}\"\nnode = {}\nto = \"ground\"\n\
             kxx = {:e}\nkyy = {:e}\nk_tilt = {:e}\n",
            s.node, s.k, s.k, s.k_tilt
        );
    }
    for (i, d) in disks.iter().enumerate() {
        t += &format!(
            "\n[[disks]]\nname = \"disk {i}\"\nnode = {}\nmass = {:e}\n\
             polar_inertia = {:e}\ndiametral_inertia = {:e}\n",
            d.node, d.mass, d.polar, d.diametral
        );
    }
    t
}

fn build(text: &str) -> Model {
    let rig = parse_rig(text, "beam_analytic.toml").expect("valid rig");
    Model::build(&rig, None).expect("model builds")
}

/// Point supports (x, y only) at both ends.
fn simply_supported(shaft: &Shaft, k: f64) -> Model {
    let supports = [
        Support {
            node: 1,
            k,
            k_tilt: 0.0,
        },
        Support {
            node: shaft.last_node(),
            k,
            k_tilt: 0.0,
        },
    ];
    build(&rig_toml(shaft, &supports, &[], 0.0))
}

/// Modes at shaft speed `omega` (rad/s).
fn modes_at(model: &Model, omega: f64) -> Vec<Mode> {
    let c = model.damping_at(&[omega]);
    complex_modes(&model.mass, &c, &model.stiffness, &model.whirl_pairs()).expect("modes")
}

/// The first `count` bending frequencies (rad/s) of an isotropic, non-rotating
/// model: modes come in x/y pairs, so pair j is modes 2j and 2j+1. Checks
/// that both members of each pair agree.
fn bending_pairs(model: &Model, count: usize) -> Vec<f64> {
    let modes = modes_at(model, 0.0);
    assert!(modes.len() >= 2 * count, "only {} modes", modes.len());
    (0..count)
        .map(|j| {
            let (a, b) = (
                2.0 * PI * modes[2 * j].frequency_hz,
                2.0 * PI * modes[2 * j + 1].frequency_hz,
            );
            assert!(rel(a, b) < 1e-8, "pair {j} split: {a} vs {b} rad/s");
            a
        })
        .collect()
}

/// Relative frequency error still due to supports of stiffness `k`:
/// the error of a stiff spring support goes as 1/k, so
/// w(inf) - w(k) ~ (10/9) (w(10 k) - w(k)).
fn support_error(shaft: &Shaft, k: f64, count: usize) -> Vec<f64> {
    let w1 = bending_pairs(&simply_supported(shaft, k), count);
    let w10 = bending_pairs(&simply_supported(shaft, 10.0 * k), count);
    w1.iter()
        .zip(&w10)
        .map(|(a, b)| (b - a).abs() * 10.0 / 9.0 / b)
        .collect()
}

// ---------------------------------------------------------------- theory

/// Timoshenko (1921) simply supported beam, lower (bending) branch of mode n.
///
/// With w = W sin(k z), psi = P cos(k z), k = n pi / L, the equations
/// rho A w_tt = kGA (w'' - psi') and rho I psi_tt = EI psi'' + kGA (w' - psi)
/// give det [[kGA k^2 - rho A W2, -kGA k], [-kGA k, EI k^2 + kGA - rho I W2]] = 0,
/// i.e. (rho A)(rho I) W2^2 - [kGA k^2 rho I + (EI k^2 + kGA) rho A] W2
/// + kGA EI k^4 = 0. Returns sqrt of the lower root W2.
fn timoshenko_ss(n: u32, length: f64, d: f64) -> f64 {
    let (a, i) = solid_section(d);
    let kga = cowper_solid(NU) * shear_modulus() * a;
    let ei = E * i;
    let k = f64::from(n) * PI / length;
    let qa = RHO * a * RHO * i;
    let qb = kga * k * k * RHO * i + (ei * k * k + kga) * RHO * a;
    let qc = kga * ei * k.powi(4);
    // lower root in the cancellation-free form 2c / (b + sqrt(b^2 - 4ac))
    (2.0 * qc / (qb + (qb * qb - 4.0 * qa * qc).sqrt())).sqrt()
}

/// Euler-Bernoulli simply supported beam, mode n (rad/s).
fn euler_bernoulli_ss(n: u32, length: f64, d: f64) -> f64 {
    let (a, i) = solid_section(d);
    (f64::from(n) * PI / length).powi(2) * (E * i / (RHO * a)).sqrt()
}

/// Checks the first four bending frequencies of a simply supported shaft
/// against `theory`; returns the FE frequencies (rad/s).
fn check_simply_supported(shaft: &Shaft, k: f64, theory: impl Fn(u32) -> f64) -> Vec<f64> {
    let w = bending_pairs(&simply_supported(shaft, k), 4);
    let support = support_error(shaft, k, 4);
    for n in 1..=4u32 {
        let j = n as usize - 1;
        let want = theory(n);
        let e = rel(w[j], want);
        println!(
            "mode {n}: FE {:.3} rad/s, theory {want:.3} rad/s, error {:.4}%, support error {:.1e}",
            w[j],
            100.0 * e,
            support[j]
        );
        assert!(
            support[j] < 1e-4,
            "mode {n}: supports not stiff enough ({:.1e})",
            support[j]
        );
        assert!(
            e < 5e-3,
            "mode {n}: {} vs {want} rad/s ({:.3}%)",
            w[j],
            100.0 * e
        );
    }
    w
}

// ---------------------------------------------------------------- tests

/// Thick shaft (L/D = 5): shear and rotary inertia lower the frequencies well
/// below Euler-Bernoulli; the element must follow Timoshenko (1921).
#[test]
fn simply_supported_thick_timoshenko_first_four() {
    let shaft = Shaft {
        length: 0.5,
        diameter: 0.1,
        elements: 40,
        density: RHO,
    };
    let theory = |n| timoshenko_ss(n, 0.5, 0.1);
    let w = check_simply_supported(&shaft, 1e14, theory);
    // The interdependent element has a constant shear strain per element, so
    // with thick shafts its frequencies converge as h^2: the Richardson
    // extrapolation of 40 and 80 elements must hit the continuum solution.
    let fine = Shaft {
        elements: 80,
        ..shaft
    };
    let w80 = bending_pairs(&simply_supported(&fine, 1e14), 4);
    for n in 1..=4u32 {
        let j = n as usize - 1;
        let extrapolated = (4.0 * w80[j] - w[j]) / 3.0;
        let e = rel(extrapolated, theory(n));
        println!(
            "mode {n}: 80 elements error {:.4}%, extrapolated error {:.1e}%",
            100.0 * rel(w80[j], theory(n)),
            100.0 * e
        );
        assert!(e < 1e-4, "mode {n}: extrapolated {extrapolated} rad/s");
    }
    // The shear effect must be large enough that an Euler-Bernoulli element
    // would fail the 0.5 % tolerance above.
    let ratio_theory = timoshenko_ss(4, 0.5, 0.1) / euler_bernoulli_ss(4, 0.5, 0.1);
    let ratio_fe = w[3] / euler_bernoulli_ss(4, 0.5, 0.1);
    println!("mode 4 Timoshenko / Euler-Bernoulli: theory {ratio_theory:.4}, FE {ratio_fe:.4}");
    assert!(ratio_theory < 0.95, "{ratio_theory}");
    assert!(ratio_fe < 0.95, "{ratio_fe}");
}

/// Slender shaft (L/D = 100): the Timoshenko element tends to Euler-Bernoulli.
#[test]
fn simply_supported_slender_euler_bernoulli_first_four() {
    let shaft = Shaft {
        length: 2.0,
        diameter: 0.02,
        elements: 40,
        density: RHO,
    };
    let w = check_simply_supported(&shaft, 1e11, |n| euler_bernoulli_ss(n, 2.0, 0.02));
    // What remains is the physical shear and rotary-inertia effect,
    // ~ (n pi r / L)^2 (1 + E / (kappa G)) / 2 = 0.19 % for mode 4: the same
    // model matches Timoshenko (1921) much more closely.
    for n in 1..=4u32 {
        let e = rel(w[n as usize - 1], timoshenko_ss(n, 2.0, 0.02));
        println!("mode {n}: error against Timoshenko {:.1e}%", 100.0 * e);
        assert!(e < 1e-4, "mode {n}: {e:e}");
    }
}

/// Simply supported shaft under its own weight q = rho A g (Roark, ch. 8:
/// bending, plus the shear deflection M(L/2) / (kappa G A)):
/// v(L/2) = 5 q L^4 / (384 EI) + q L^2 / (8 kappa G A) (+ the rigid sink
/// q L / (2 k) of the two spring supports, exact).
#[test]
fn static_gravity_deflection_with_shear() {
    let (length, d, g, k) = (0.8, 0.1, 9.81, 1e12);
    let shaft = Shaft {
        length,
        diameter: d,
        elements: 20,
        density: RHO,
    };
    let supports = [
        Support {
            node: 1,
            k,
            k_tilt: 0.0,
        },
        Support {
            node: shaft.last_node(),
            k,
            k_tilt: 0.0,
        },
    ];
    let model = build(&rig_toml(&shaft, &supports, &[], g));
    let eq = static_equilibrium(&model).expect("equilibrium");
    let mid = model
        .node_dof(shaft.elements as u32 / 2 + 1)
        .expect("mid node");
    let got = -eq.u[mid + 1];

    let (a, i) = solid_section(d);
    let q = RHO * a * g;
    let bending = 5.0 * q * length.powi(4) / (384.0 * E * i);
    let shear = q * length * length / (8.0 * cowper_solid(NU) * shear_modulus() * a);
    let sink = q * length / (2.0 * k);
    let want = bending + shear + sink;
    let e = rel(got, want);
    println!(
        "midspan: FE {got:.6e} m, theory {want:.6e} m (bending {bending:.4e}, shear {shear:.4e}, \
         supports {sink:.1e}), error {:.2e}%",
        100.0 * e
    );
    assert!(
        shear > 0.01 * want,
        "shear term only {:.2}%",
        100.0 * shear / want
    );
    assert!(e < 5e-3, "{got} vs {want} m ({:.3}%)", 100.0 * e);
    // without the shear term the result would be off by more than the tolerance
    assert!(rel(got, bending + sink) > 1e-2);
    // the other DOFs of the midspan node stay at rest
    assert!(eq.u[mid].abs() < 1e-9 * want);
}

/// Lowest positive root w of `f`, searched on (0, w_max] where f(0) > 0 and
/// f(w_max) < 0: first sign change on a fine grid, then bisection.
fn lowest_root(f: impl Fn(f64) -> f64, w_max: f64) -> f64 {
    assert!(f(0.0) > 0.0 && f(w_max) < 0.0);
    let steps = 20_000;
    let mut lo = 0.0;
    let mut hi = w_max;
    for s in 1..=steps {
        let w = w_max * f64::from(s) / f64::from(steps);
        if f(w) <= 0.0 {
            hi = w;
            lo = w_max * f64::from(s - 1) / f64::from(steps);
            break;
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// Rigid disk on the free end of a massless Timoshenko cantilever
/// (Friswell et al. 2010, ch. 5). The tip flexibility on (w, phi),
/// phi = dw/dz, is the inverse of the Timoshenko element stiffness with
/// node 1 clamped, EI / (L^3 (1 + Phi)) [[12, -6L], [-6L, (4 + Phi) L^2]],
/// Phi = 12 EI / (kappa G A L^2) (exact for a massless Timoshenko beam, so
/// one element or several give the same), plus the compliance of the clamp
/// springs carried to the tip by rigid-body motion, w = w1 + L phi1:
/// [[1/k + L^2/k_t, L/k_t], [L/k_t, 1/k_t]]. For circular whirl
/// x = r cos wt, y = r sin wt with spin Omega, the disk equations give
/// det [[k11 - m w^2, k12], [k12, k22 - Id w^2 + s Ip Omega w]] = 0,
/// s = +1 forward (gyroscopic stiffening, rises with Omega), s = -1 backward.
#[test]
fn overhung_disk_gyroscopic_whirl() {
    let (length, d) = (0.3, 0.04);
    let (m, id, ip) = (5.0, 0.02, 0.04);
    // Clamp springs: stiff against the shaft (3 EI / L^3 = 2.9e6 N/m), their
    // compliance is in the analytic model. Not 1e13: with near-massless clamp
    // DOFs that would put max |lambda| above 1e8 times the disk modes, which
    // complex_modes then drops as rigid-body modes (ZERO_REL_TOL).
    let (kc, kt) = (1e10, 1e8);
    // shaft mass 1e-2 * A L = 3.8e-6 kg: 7.5e-7 of the disk's
    let shaft = Shaft {
        length,
        diameter: d,
        elements: 3,
        density: 1e-2,
    };
    let tip = shaft.last_node();
    let supports = [Support {
        node: 1,
        k: kc,
        k_tilt: kt,
    }];
    let disks = [Disk {
        node: tip,
        mass: m,
        diametral: id,
        polar: ip,
    }];
    let model = build(&rig_toml(&shaft, &supports, &disks, 0.0));

    let (a, i) = solid_section(d);
    let ei = E * i;
    let kga = cowper_solid(NU) * shear_modulus() * a;
    let phi = 12.0 * ei / (kga * length * length);
    // beam flexibility = inverse of the clamped tip block
    let c = ei / (length.powi(3) * (1.0 + phi));
    let (b11, b12, b22) = (
        12.0 * c,
        -6.0 * length * c,
        (4.0 + phi) * length * length * c,
    );
    let det = b11 * b22 - b12 * b12;
    let f11 = b22 / det + 1.0 / kc + length * length / kt;
    let f12 = -b12 / det + length / kt;
    let f22 = b11 / det + 1.0 / kt;
    let det = f11 * f22 - f12 * f12;
    let (k11, k12, k22) = (f22 / det, -f12 / det, f11 / det);
    println!(
        "Phi = {phi:.4}, condensed tip stiffness {:.5e} N/m (rigid clamp {:.5e})",
        k11 - k12 * k12 / k22,
        b11 - b12 * b12 / b22
    );
    let whirl = |omega: f64, s: f64| {
        lowest_root(
            |w| (k11 - m * w * w) * (k22 - id * w * w + s * ip * omega * w) - k12 * k12,
            (k11 / m).sqrt(),
        )
    };

    let mut last: Option<(f64, f64)> = None;
    for rpm in [0.0, 1000.0, 3000.0, 6000.0] {
        let omega = rpm * PI / 30.0;
        let (fwd, bwd) = (whirl(omega, 1.0), whirl(omega, -1.0));
        let modes = modes_at(&model, omega);
        // every mode is oscillatory: none was mistaken for a rigid-body mode
        assert_eq!(modes.len(), model.ndof, "{rpm} rpm");
        if rpm == 0.0 {
            // degenerate pair: no whirl direction to check
            assert!(rel(fwd, bwd) < 1e-12);
            for mode in &modes[..2] {
                let e = rel(2.0 * PI * mode.frequency_hz, fwd);
                println!(
                    "{rpm} rpm: FE {:.4} Hz, error {:.2e}%",
                    mode.frequency_hz,
                    100.0 * e
                );
                assert!(e < 1e-3, "{mode:?} vs {fwd} rad/s");
            }
        } else {
            let find = |kind: Whirl| {
                modes
                    .iter()
                    .find(|md| md.whirl == kind)
                    .unwrap_or_else(|| panic!("no {kind:?} mode at {rpm} rpm"))
            };
            let (f_fe, b_fe) = (find(Whirl::Forward), find(Whirl::Backward));
            for (label, mode, want) in [("forward", f_fe, fwd), ("backward", b_fe, bwd)] {
                let got = 2.0 * PI * mode.frequency_hz;
                let e = rel(got, want);
                println!(
                    "{rpm} rpm {label}: FE {:.4} Hz, theory {:.4} Hz, error {:.2e}%",
                    mode.frequency_hz,
                    want / (2.0 * PI),
                    100.0 * e
                );
                assert!(e < 1e-3, "{rpm} rpm {label}: {got} vs {want} rad/s");
                assert!(mode.damping_ratio.abs() < 1e-6, "{mode:?}");
            }
            // the lowest mode is the first backward one, the first forward
            // one is next
            assert_eq!(modes[0].whirl, Whirl::Backward);
            assert_eq!(modes[1].whirl, Whirl::Forward);
        }
        // forward rises with speed, backward falls (theory and FE labels)
        if let Some((f0, b0)) = last {
            assert!(fwd > f0 && bwd < b0, "{rpm} rpm: {fwd} / {bwd} rad/s");
        }
        last = Some((fwd, bwd));
    }
}

/// Cowper (1966), hollow circular section with m = d_i / d_o:
/// kappa = 6 (1 + nu) (1 + m^2)^2 / ((7 + 6 nu)(1 + m^2)^2 + (20 + 12 nu) m^2).
#[test]
fn cowper_factor_hollow() {
    let (od, di, nu) = (0.05, 0.036, 0.3);
    let m2 = (di / od) * (di / od);
    let b = (1.0 + m2) * (1.0 + m2);
    let want = 6.0 * (1.0 + nu) * b / ((7.0 + 6.0 * nu) * b + (20.0 + 12.0 * nu) * m2);
    let sec = Section {
        outer_diameter: od,
        inner_diameter: di,
        youngs_modulus: E,
        poisson_ratio: nu,
        density: RHO,
    };
    let got = sec.shear_factor();
    println!("Cowper hollow: {got:.6} vs {want:.6}");
    // by hand: m^2 = 0.5184, (1 + m^2)^2 = 2.30553856, kappa = 17.98320077 / 32.52297933
    assert!((want - 0.552938).abs() < 1e-6, "{want}");
    assert!(rel(got, want) < 1e-12, "{got} vs {want}");
    // and the section properties used by the element
    assert!(rel(sec.area(), PI / 4.0 * (od * od - di * di)) < 1e-14);
    assert!(rel(sec.second_moment(), PI / 64.0 * (od.powi(4) - di.powi(4))) < 1e-14);
    assert!(rel(sec.shear_modulus(), E / (2.0 * (1.0 + nu))) < 1e-14);
}
