//! The hydraulic actuator model against closed forms: stall torque, the blocked-load pressure
//! build-up after a valve step, the blocked-load response to a small 20 Hz valve sine, and an
//! isolated actuator's leakage-only pressure decay; the friction's tanh against libm's.

use host_sim::config::PlantConfig;
use host_sim::hydraulics::{self, Actuator, HydraulicParams};

const DT: f64 = 5e-5;

fn params() -> HydraulicParams {
    PlantConfig::checked_in().unwrap().hydraulics
}

#[test]
fn stall_torque_is_supply_pressure_times_area_times_moment_arm() {
    let p = params();
    for q in [-1.0, -0.3, 0.0, 0.5, 1.2] {
        for u in [1.0, -1.0] {
            let mut a = Actuator::new(&p);
            let mut tau = 0.0;
            for _ in 0..(0.2 / DT) as usize {
                tau = a.step(&p, DT, u, q, 0.0);
            }
            let r = p.moment_arm(q);
            let want = if u > 0.0 {
                p.stall_torque(q)
            } else {
                -r * (p.supply_pa * p.area_rod_m2 - p.return_pa * p.area_cap_m2)
            };
            println!(
                "q = {q:+.1}, u = {u:+.0}: stall torque {tau:+8.2} N·m, p_s·A·r = {want:+8.2} N·m (r = {:.4} m)",
                r
            );
            // Within 0.3 % (docs/plant.md's figure; 0.27 % the worst): at stall the chambers sit a
            // little short of supply and return, where the cross-piston leakage balances the
            // (regularised) orifice flow.
            assert!(
                (tau - want).abs() < 3e-3 * want.abs(),
                "q {q} u {u}: {tau} vs {want}"
            );
        }
    }
}

/// Blocked piston, valve step to x_v: with V fixed, ṗ_A = (β/V_A) K_v x_v √(p_s − p_A) gives
/// √(p_s − p_A) falling linearly, p_A(t) = p_s − (√(p_s − p_A0) − c_A t)², and likewise p_B
/// towards the return pressure. The simulation adds the spool's lag (≈ 2ζ/ω_v) and the √
/// regularisation (which slows the last few percent as a chamber nears supply or return), so up
/// to 90 % of the final force it must follow the closed form delayed by that lag, to 2 % of the
/// stall force.
#[test]
fn blocked_load_valve_step_follows_the_closed_form_pressure_build_up() {
    // The closed form has no cross-piston leakage (the 20 Hz test below covers it).
    let p = HydraulicParams {
        leakage_m3pspa: 0.0,
        ..params()
    };
    let xv = 0.2;
    let mut a = Actuator::new(&p);
    let (pa0, pb0) = (a.p_a, a.p_b);
    let v_a = p.dead_volume_m3 + p.area_cap_m2 * 0.5 * p.stroke_m;
    let v_b = p.dead_volume_m3 + p.area_rod_m2 * 0.5 * p.stroke_m;
    let kv = p.flow_gain();
    let c_a = p.bulk_modulus_pa * kv * xv / (2.0 * v_a);
    let c_b = p.bulk_modulus_pa * kv * xv / (2.0 * v_b);
    let closed = |t: f64| {
        let ya = ((p.supply_pa - pa0).sqrt() - c_a * t).max(0.0);
        let yb = ((pb0 - p.return_pa).sqrt() - c_b * t).max(0.0);
        (p.supply_pa - ya * ya) * p.area_cap_m2 - (p.return_pa + yb * yb) * p.area_rod_m2
    };
    let lag = 2.0 * p.valve_damping / (2.0 * std::f64::consts::PI * p.valve_hz);
    let stall = p.supply_pa * p.area_cap_m2;
    let mut worst: f64 = 0.0;
    let (mut t10, mut t90) = (None, None);
    let f_final = closed(1.0);
    for k in 1..=(0.03 / DT) as usize {
        let t = k as f64 * DT;
        a.step(&p, DT, xv, 0.0, 0.0);
        if t > 3.0 * lag && t90.is_none() {
            worst = worst.max((a.force_n - closed(t - lag)).abs() / stall);
        }
        if t10.is_none() && a.force_n > 0.1 * f_final {
            t10 = Some(t);
        }
        if t90.is_none() && a.force_n > 0.9 * f_final {
            t90 = Some(t);
        }
    }
    let rise = t90.unwrap() - t10.unwrap();
    println!(
        "valve step to {xv}: 10-90 % force rise {:.2} ms; max deviation from the closed form (delayed {:.2} ms) {:.2} % of stall",
        rise * 1e3,
        lag * 1e3,
        worst * 100.0
    );
    // The figures of docs/plant.md: within 0.4 % of stall, 10-90 % rise 17 ms.
    assert!(worst < 0.004, "deviation {worst}");
    assert!((0.0165..0.0175).contains(&rise), "rise {rise}");
}

/// Blocked piston, small valve sine u = ε sin ωt about chambers at the mid pressure
/// p_m = (p_s + p_r)/2 (so both lands of each chamber see the same drop and the flow is odd in
/// u). Linearised: with g = K_v √(p_s − p_m), k = βC/V (C the leakage) and the spool's transfer
/// H(jω) = ω_v²/(ω_v² − ω² + 2jζω_vω),
///
/// ```text
/// (jω + k_A) δp_A − k_A δp_B = (β g/V_A) H ε,    −k_B δp_A + (jω + k_B) δp_B = −(β g/V_B) H ε
/// ```
///
/// and δF = A_A δp_A − A_B δp_B: about 90° behind the valve (each chamber integrates its flow),
/// minus the spool's lag, plus a little lead from the leakage. Bands: amplitude within 5 % and
/// phase within 2° (ε = 1 % keeps the √ nearly linear).
#[test]
fn blocked_load_20_hz_valve_sine_matches_the_linearised_model() {
    use nalgebra::Complex;
    let p = params();
    let (eps, f) = (0.01, 20.0);
    let w = 2.0 * std::f64::consts::PI * f;
    let mut a = Actuator::new(&p);
    let pm = 0.5 * (p.supply_pa + p.return_pa);
    (a.p_a, a.p_b) = (pm, pm);
    let f0 = a.p_a * p.area_cap_m2 - a.p_b * p.area_rod_m2;
    let v_a = p.dead_volume_m3 + p.area_cap_m2 * 0.5 * p.stroke_m;
    let v_b = p.dead_volume_m3 + p.area_rod_m2 * 0.5 * p.stroke_m;
    let g = p.flow_gain() * (p.supply_pa - pm).sqrt();
    let beta = p.bulk_modulus_pa;
    let (ka, kb) = (beta * p.leakage_m3pspa / v_a, beta * p.leakage_m3pspa / v_b);
    let wv = 2.0 * std::f64::consts::PI * p.valve_hz;
    let h =
        Complex::new(wv * wv, 0.0) / Complex::new(wv * wv - w * w, 2.0 * p.valve_damping * wv * w);
    let jw = Complex::new(0.0, w);
    let (ra, rb) = (h * (beta * g / v_a * eps), -h * (beta * g / v_b * eps));
    // [[jω + k_A, −k_A], [−k_B, jω + k_B]] [δp_A, δp_B] = [r_A, r_B] by Cramer's rule.
    let det = (jw + ka) * (jw + kb) - ka * kb;
    let dpa = (ra * (jw + kb) + rb * ka) / det;
    let dpb = ((jw + ka) * rb + kb * ra) / det;
    let df = dpa * p.area_cap_m2 - dpb * p.area_rod_m2;
    let (amp, want_phase) = (df.norm(), df.arg());
    // Run 5 periods to settle, then project 5 periods onto sin and cos.
    let period = 1.0 / f;
    let (mut s, mut c, mut n) = (0.0, 0.0, 0);
    for k in 0..(10.0 * period / DT) as usize {
        let t = k as f64 * DT;
        a.step(&p, DT, eps * (w * t).sin(), 0.0, 0.0);
        if t >= 5.0 * period {
            let dfo = a.force_n - f0;
            s += dfo * (w * (t + DT)).sin();
            c += dfo * (w * (t + DT)).cos();
            n += 1;
        }
    }
    let (s, c) = (2.0 * s / n as f64, 2.0 * c / n as f64);
    let got_amp = s.hypot(c);
    let got_phase = c.atan2(s);
    println!(
        "20 Hz, ε = {eps}: force amplitude {got_amp:.1} N (linear model {amp:.1} N), phase {:.1}° (linear model {:.1}°)",
        got_phase.to_degrees(),
        want_phase.to_degrees()
    );
    // The figures of docs/plant.md: 1 % in amplitude, 1° in phase.
    assert!((got_amp - amp).abs() < 0.01 * amp);
    assert!((got_phase - want_phase).abs() < 1f64.to_radians());
}

/// Isolation valves closed, the servo valve fully open: no oil passes the servo valve, so with
/// the piston blocked only the cross-piston leakage moves oil, from the higher-pressure chamber
/// to the lower. With V fixed, d(p_A − p_B)/dt = −βC(1/V_A + 1/V_B)(p_A − p_B): the difference
/// decays exponentially with that rate, and β-weighted oil is conserved,
/// V_A p_A + V_B p_B constant. Opening the isolation valves again, the same servo command drives
/// the cap side to supply as the stall test does.
#[test]
fn an_isolated_actuator_passes_no_flow_and_only_leaks_across_its_piston() {
    let p = params();
    let mut a = Actuator::new(&p);
    // A load held: cap side high, rod side low.
    a.p_a = 0.8 * p.supply_pa;
    a.p_b = 0.2 * p.supply_pa;
    a.isolated = true;
    let v_a = p.dead_volume_m3 + p.area_cap_m2 * 0.5 * p.stroke_m;
    let v_b = p.dead_volume_m3 + p.area_rod_m2 * 0.5 * p.stroke_m;
    let (d0, oil0) = (a.p_a - a.p_b, v_a * a.p_a + v_b * a.p_b);
    let rate = p.bulk_modulus_pa * p.leakage_m3pspa * (1.0 / v_a + 1.0 / v_b);
    let t = 0.5;
    for _ in 0..(t / DT) as usize {
        a.step(&p, DT, 1.0, 0.0, 0.0);
    }
    let d = a.p_a - a.p_b;
    let want = d0 * (-rate * t).exp();
    let oil = v_a * a.p_a + v_b * a.p_b;
    println!(
        "isolated 0.5 s, valve open: p_A − p_B {:.4} MPa (closed form {:.4} MPa, from {:.1}); oil {oil:.6e} (from {oil0:.6e})",
        d * 1e-6,
        want * 1e-6,
        d0 * 1e-6
    );
    assert!((d - want).abs() < 1e-3 * d0, "{d} vs {want}");
    assert!((oil - oil0).abs() < 1e-9 * oil0, "{oil} vs {oil0}");
    // Open again: the cap side fills toward supply within 20 ms.
    a.isolated = false;
    for _ in 0..(0.02 / DT) as usize {
        a.step(&p, DT, 1.0, 0.0, 0.0);
    }
    assert!(a.p_a > 0.95 * p.supply_pa, "{}", a.p_a);
}

/// The friction's tanh (one `exp`) against libm's over the velocities a joint sees (|ẋ|/v₀ up
/// to 10⁴ and a sweep near zero, where its relative error is largest): within 3e-16, odd,
/// saturating at ±1, and NaN for NaN.
#[test]
fn the_friction_tanh_matches_libm_s() {
    let mut worst: f64 = 0.0;
    for i in -200_000..=200_000 {
        let x = i as f64 * 5e-5;
        for x in [x, x * 1e-4, x * 1e2] {
            let e = (hydraulics::tanh(x) - x.tanh()).abs();
            worst = worst.max(e);
            assert_eq!(hydraulics::tanh(-x), -hydraulics::tanh(x));
        }
    }
    assert!(worst <= 3e-16, "worst |Δ| {worst:e}");
    assert_eq!(hydraulics::tanh(800.0), 1.0);
    assert_eq!(hydraulics::tanh(-800.0), -1.0);
    assert!(hydraulics::tanh(f64::NAN).is_nan());
    assert_eq!(hydraulics::tanh(0.0), 0.0);
}
