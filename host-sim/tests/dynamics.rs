//! The plant's rigid-body dynamics against its own invariants: mass-matrix symmetry and
//! definiteness, RNEA ∘ ABA = identity, M q̈ + h = τ, energy conservation in a passive
//! zero-gravity tumble, and momentum conservation with internal torques.

use host_sim::dynamics::algorithms::{self, State};
use host_sim::dynamics::spatial::SVec;
use host_sim::dynamics::{Model, PRIMUS_URDF, Workspace};
use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn models() -> Vec<(String, Model)> {
    // The robot and a second, different description: every link 30 % heavier, inertias scaled
    // with it (mass and inertia attributes are the only numbers multiplied).
    // And the robot on the general path (no coordinate-axis or translation-only shortcuts).
    let heavy = scale_masses(PRIMUS_URDF, 1.3);
    let primus = Model::from_urdf_str(PRIMUS_URDF).unwrap();
    vec![
        ("primus, general path".into(), primus.without_fast_paths()),
        ("primus".into(), primus),
        ("primus×1.3".into(), Model::from_urdf_str(&heavy).unwrap()),
    ]
}

fn scale_masses(urdf: &str, k: f64) -> String {
    let mut out = String::new();
    for line in urdf.lines() {
        let mut l = line.to_string();
        for attr in ["value", "ixx", "iyy", "izz"] {
            let key = format!("{attr}=\"");
            if let Some(start) = l.find(&key) {
                let s = start + key.len();
                let e = s + l[s..].find('"').unwrap();
                let v: f64 = l[s..e].parse().unwrap();
                l = format!("{}{}{}", &l[..s], v * k, &l[e..]);
            }
        }
        out.push_str(&l);
        out.push('\n');
    }
    out
}

fn random_state(m: &Model, r: &mut ChaCha8Rng) -> State {
    let mut s = State::zero(
        m,
        Vector3::new(
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
            r.random_range(0.5..1.5),
        ),
    );
    s.base_rot = UnitQuaternion::from_euler_angles(
        r.random_range(-1.0..1.0),
        r.random_range(-1.0..1.0),
        r.random_range(-3.0..3.0),
    );
    for i in 0..m.n_joints() {
        s.q[i] = r.random_range(-1.0..1.0);
    }
    for i in 0..m.nv() {
        s.v[i] = r.random_range(-2.0..2.0);
    }
    s
}

fn random_wrenches(m: &Model, r: &mut ChaCha8Rng) -> Vec<SVec> {
    (0..m.bodies.len())
        .map(|_| SVec::from_fn(|_, _| r.random_range(-20.0..20.0)))
        .collect()
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut r = ChaCha8Rng::seed_from_u64(1);
    for (name, m) in models() {
        let mut ws = Workspace::new(&m);
        let mut mm = DMatrix::zeros(m.nv(), m.nv());
        for _ in 0..50 {
            let s = random_state(&m, &mut r);
            algorithms::crba(&m, &s, &mut ws, &mut mm);
            assert!(
                (&mm - mm.transpose()).amax() < 1e-12 * mm.amax(),
                "{name}: not symmetric"
            );
            let eig = mm.clone().symmetric_eigenvalues();
            assert!(
                eig.min() > 0.0,
                "{name}: not positive definite, min eigenvalue {}",
                eig.min()
            );
            // The base block's mass entries are the total mass.
            for k in 3..6 {
                assert!((mm[(k, k)] - m.total_mass()).abs() < 1e-9, "{name}");
            }
        }
    }
}

#[test]
fn rnea_inverts_aba_and_crba_matches_rnea() {
    let mut r = ChaCha8Rng::seed_from_u64(2);
    for (name, m) in models() {
        let mut ws = Workspace::new(&m);
        let nv = m.nv();
        let mut acc = DVector::zeros(nv);
        let mut tau_back = DVector::zeros(nv);
        let mut h = DVector::zeros(nv);
        let mut mm = DMatrix::zeros(nv, nv);
        for _ in 0..100 {
            let s = random_state(&m, &mut r);
            let f_ext = random_wrenches(&m, &mut r);
            let mut tau = DVector::from_fn(nv, |_, _| r.random_range(-100.0..100.0));
            for k in 0..6 {
                tau[k] = 0.0; // unactuated base
            }
            assert!(algorithms::aba(&m, &s, &tau, &f_ext, &mut ws, &mut acc));
            algorithms::rnea(&m, &s, &acc, &f_ext, &mut ws, &mut tau_back);
            let err = (&tau_back - &tau).amax();
            assert!(err < 1e-9, "{name}: |RNEA(ABA(τ)) − τ| = {err:e}");
            // M q̈ + h = τ with h = RNEA(q, v, 0).
            algorithms::crba(&m, &s, &mut ws, &mut mm);
            algorithms::rnea(&m, &s, &DVector::zeros(nv), &f_ext, &mut ws, &mut h);
            let resid = (&mm * &acc + &h - &tau).amax();
            assert!(resid < 1e-9, "{name}: |M q̈ + h − τ| = {resid:e}");
        }
    }
}

/// The coordinate-axis and translation-only fast paths (plane rotations, column picks; the
/// block-structured ABA of the fast kernel and the dense one of the reference kernel) give the
/// general path's kinematics, accelerations, inverse dynamics and mass matrix.
#[test]
fn fast_paths_match_the_general_path() {
    let fast = Model::from_urdf_str(PRIMUS_URDF).unwrap();
    assert!(
        fast.bodies
            .iter()
            .skip(1)
            .all(|b| b.axis_index.is_some() && b.tree_is_translation),
        "the robot's joints all take the fast path"
    );
    let general = fast.without_fast_paths();
    let mut r = ChaCha8Rng::seed_from_u64(5);
    let (mut wf, mut wg) = (Workspace::new(&fast), Workspace::new(&general));
    let nv = fast.nv();
    let (mut af, mut ag) = (DVector::zeros(nv), DVector::zeros(nv));
    let (mut tf, mut tg) = (DVector::zeros(nv), DVector::zeros(nv));
    let (mut mf, mut mg) = (DMatrix::zeros(nv, nv), DMatrix::zeros(nv, nv));
    for _ in 0..50 {
        let s = random_state(&fast, &mut r);
        let f_ext = random_wrenches(&fast, &mut r);
        let tau = DVector::from_fn(nv, |i, _| {
            if i < 6 {
                0.0
            } else {
                r.random_range(-100.0..100.0)
            }
        });
        assert!(algorithms::aba(&fast, &s, &tau, &f_ext, &mut wf, &mut af));
        assert!(algorithms::aba(
            &general, &s, &tau, &f_ext, &mut wg, &mut ag
        ));
        for (x, y) in wf.x_world.iter().zip(&wg.x_world) {
            assert!((x.e - y.e).amax() < 1e-14 && (x.r - y.r).amax() < 1e-14);
        }
        let e = (&af - &ag).amax() / ag.amax();
        assert!(e < 1e-11, "ABA: relative difference {e:e}");
        // The reference kernel's ABA on the robot (dense articulated inertias with the plane
        // rotations and column picks): the general path's too.
        let mut ad = DVector::zeros(nv);
        algorithms::kinematics(&fast, &s, &mut wf, true);
        assert!(algorithms::aba_dense(
            &fast, &s, &tau, &f_ext, &mut wf, &mut ad
        ));
        let e = (&ad - &ag).amax() / ag.amax();
        assert!(e < 1e-11, "dense ABA: relative difference {e:e}");
        algorithms::rnea(&fast, &s, &af, &f_ext, &mut wf, &mut tf);
        algorithms::rnea(&general, &s, &af, &f_ext, &mut wg, &mut tg);
        assert!((&tf - &tg).amax() < 1e-9 * tg.amax().max(1.0));
        algorithms::crba(&fast, &s, &mut wf, &mut mf);
        algorithms::crba(&general, &s, &mut wg, &mut mg);
        assert!((&mf - &mg).amax() < 1e-12 * mg.amax());
    }
}

/// One RK4 step of the full floating-base state (configuration rates from ν, ν̇ from ABA).
fn rk4(m: &Model, s: &State, tau: &DVector<f64>, dt: f64, ws: &mut Workspace) -> State {
    let f_ext = vec![SVec::zeros(); m.bodies.len()];
    let mut deriv = |st: &State| {
        let mut a = DVector::zeros(m.nv());
        assert!(algorithms::aba(m, st, tau, &f_ext, ws, &mut a));
        let (pd, w, qd) = algorithms::config_rates(st);
        (pd, w, qd, a)
    };
    let step =
        |st: &State, k: &(Vector3<f64>, Vector3<f64>, DVector<f64>, DVector<f64>), h: f64| {
            let mut n = algorithms::integrate_config(st, &k.0, &k.1, &k.2, h);
            n.v = &st.v + &k.3 * h;
            n
        };
    let k1 = deriv(s);
    let k2 = deriv(&step(s, &k1, 0.5 * dt));
    let k3 = deriv(&step(s, &k2, 0.5 * dt));
    let k4 = deriv(&step(s, &k3, dt));
    let avg = (
        (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0) / 6.0,
        (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1) / 6.0,
        (&k1.2 + 2.0 * &k2.2 + 2.0 * &k3.2 + &k4.2) / 6.0,
        (&k1.3 + 2.0 * &k2.3 + 2.0 * &k3.3 + &k4.3) / 6.0,
    );
    step(s, &avg, dt)
}

#[test]
fn passive_zero_gravity_tumble_conserves_energy() {
    let mut r = ChaCha8Rng::seed_from_u64(3);
    for (name, mut m) in models() {
        m.gravity = Vector3::zeros();
        let mut ws = Workspace::new(&m);
        let mut s = random_state(&m, &mut r);
        s.v *= 0.5;
        let tau = DVector::zeros(m.nv());
        let (t0, _) = algorithms::energy(&m, &s, &mut ws);
        let dt = 2e-4;
        for _ in 0..(2.0 / dt) as usize {
            s = rk4(&m, &s, &tau, dt, &mut ws);
        }
        let (t1, _) = algorithms::energy(&m, &s, &mut ws);
        let drift = ((t1 - t0) / t0).abs();
        println!(
            "{name}: kinetic energy {t0:.6} J → {t1:.6} J over 2 s, relative drift {drift:.2e}"
        );
        // The figure of docs/plant.md: 1e-14 over 2 s (asserted ≤ 1e-13).
        assert!(drift < 1e-13, "{name}: relative energy drift {drift:e}");
    }
}

#[test]
fn internal_torques_conserve_momentum_in_zero_gravity() {
    let mut r = ChaCha8Rng::seed_from_u64(4);
    for (name, mut m) in models() {
        m.gravity = Vector3::zeros();
        let mut ws = Workspace::new(&m);
        let mut s = random_state(&m, &mut r);
        s.v *= 0.3;
        // Moderate torques: the light intermediate links (3e-4 kg·m²) spin up fast under more.
        let mut tau = DVector::from_fn(m.nv(), |_, _| r.random_range(-1.0..1.0));
        for k in 0..6 {
            tau[k] = 0.0;
        }
        let h0 = algorithms::momentum(&m, &s, &mut ws);
        let dt = 1e-4;
        for _ in 0..5000 {
            s = rk4(&m, &s, &tau, dt, &mut ws);
        }
        let h1 = algorithms::momentum(&m, &s, &mut ws);
        let err = (h1 - h0).amax() / h0.amax().max(1.0);
        println!("{name}: momentum change over 0.5 s with joint torques: {err:.2e} (relative)");
        assert!(err < 1e-8, "{name}: momentum not conserved: {err:e}");
    }
}

#[test]
fn free_fall_accelerates_the_base_at_g() {
    for (name, m) in models() {
        let mut ws = Workspace::new(&m);
        let s = State::zero(&m, Vector3::new(0.0, 0.0, 1.0));
        let mut a = DVector::zeros(m.nv());
        algorithms::aba(
            &m,
            &s,
            &DVector::zeros(m.nv()),
            &vec![SVec::zeros(); m.bodies.len()],
            &mut ws,
            &mut a,
        );
        // Base at identity orientation: linear acceleration of the base origin = g, no rotation.
        assert!(
            (a[5] + 9.80665).abs() < 1e-12 && a[3].abs() < 1e-12 && a[0].abs() < 1e-12,
            "{name}: {a}"
        );
        assert!(
            a.rows(6, m.n_joints()).amax() < 1e-12,
            "{name}: joints accelerate in free fall"
        );
        let com = algorithms::center_of_mass(&m, &s, &mut ws);
        println!(
            "{name}: total mass {:.3} kg, COM {:.4?} m with the base 1 m up",
            m.total_mass(),
            com
        );
    }
}
