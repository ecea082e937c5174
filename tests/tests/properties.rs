//! Invariants as property tests (proptest), beside the coverage-guided fuzz
//! targets in `fuzz/`: the QP's KKT conditions on random feasible problems, the link decoder
//! never accepting a corrupted frame, and the planner never handing out a plan with a
//! non-finite number in it.

use firmware::link::{Decoder, HEADER_LEN, MAX_FRAME, encode};
use firmware::mpc::planner::{AxisState, LipmState, StepMode, StepPlanner, StepPlanner2};
use firmware::mpc::qp::{DualActiveSet, Problem, Settings, Status, inverse_cholesky};
use firmware::mpc::{PlanRequest, StepRegion};
use hal::Side;
use proptest::prelude::*;

const N: usize = 6;
const M: usize = 10;

/// (H, f, A, b) of a QP.
type Qp = ([[f64; N]; N], [f64; N], [[f64; N]; M], [f64; M]);

/// A strictly convex QP with a known feasible point: H = LLᵀ + I/2, rows through random normals
/// with b = A·x₀ + slack (slack ≥ 0), so x₀ satisfies every row.
fn feasible_qp() -> impl Strategy<Value = Qp> {
    (
        prop::array::uniform6(prop::array::uniform6(-2.0..2.0f64)),
        prop::array::uniform6(-10.0..10.0f64),
        prop::array::uniform10(prop::array::uniform6(-3.0..3.0f64)),
        prop::array::uniform6(-1.0..1.0f64),
        prop::array::uniform10(0.0..2.0f64),
    )
        .prop_map(|(l, f, a, x0, slack)| {
            let mut h = [[0.0; N]; N];
            for i in 0..N {
                for j in 0..N {
                    let lower = |r: usize, c: usize| if c <= r { l[r][c] } else { 0.0 };
                    h[i][j] = (0..N).map(|k| lower(i, k) * lower(j, k)).sum::<f64>()
                        + if i == j { 0.5 } else { 0.0 };
                }
            }
            let mut b = [0.0; M];
            for (k, row) in a.iter().enumerate() {
                b[k] = row.iter().zip(&x0).map(|(p, q)| p * q).sum::<f64>() + slack[k];
            }
            (h, f, a, b)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// A feasible problem is solved to optimality, and its KKT residuals (stationarity, primal
    /// and dual feasibility, complementarity) are at rounding level.
    #[test]
    fn feasible_qps_meet_the_kkt_conditions((h, f, a, b) in feasible_qp()) {
        let j0 = inverse_cholesky(&h).expect("H is positive definite");
        let p = Problem::dense(&h, &j0, &f, &a, &b);
        let settings = Settings { max_iterations: 1000, ..Settings::default() };
        let s = DualActiveSet::<f64, N, M>::new().solve(&p, &settings);
        prop_assert_eq!(s.status, Status::Optimal);
        let to_vec = |m: &[[f64; N]]| m.iter().map(|r| r.to_vec()).collect::<Vec<_>>();
        let k = verification::kkt(&to_vec(&h), &f, &to_vec(&a), &b, &s.x, &s.multipliers);
        prop_assert!(k.max() <= 1e-9, "KKT {:?}", k);
    }

    /// A frame with one to three bits flipped in its kind, sequence number, payload or checksum
    /// (CRC-16/CCITT's Hamming distance is 4 at these lengths) is never accepted, and the frame
    /// after it still is. (A flip in the length field changes where the frame ends; the sync
    /// bytes are where the decoder looks for a frame.)
    #[test]
    fn a_corrupted_frame_is_never_accepted(
        kind in any::<u8>(),
        seq in any::<u16>(),
        payload in prop::collection::vec(any::<u8>(), 0..64),
        flips in prop::collection::vec(any::<prop::sample::Index>(), 1..=3),
    ) {
        let mut buf = [0u8; MAX_FRAME];
        let n = encode(kind, seq, &payload, &mut buf).unwrap();
        // Bit positions outside the sync pair (bytes 0-1) and the length (bytes 5-6).
        let bits: Vec<usize> = (0..n * 8)
            .filter(|b| !matches!(b / 8, 0 | 1 | 5 | 6))
            .collect();
        let mut chosen: Vec<usize> = flips.iter().map(|i| bits[i.index(bits.len())]).collect();
        chosen.sort_unstable();
        chosen.dedup();
        let mut bad = buf;
        for b in &chosen {
            bad[b / 8] ^= 1 << (b % 8);
        }
        let mut d = Decoder::new();
        for &byte in &bad[..n] {
            if let Some(Ok(f)) = d.push(byte) {
                prop_assert!(false, "accepted a frame with bits {:?} flipped: {:?}", chosen, f.kind);
            }
        }
        let mut good = [0u8; MAX_FRAME];
        let m = encode(7, 1, &[1, 2, 3], &mut good).unwrap();
        let mut got = None;
        for &byte in &good[..m] {
            if let Some(r) = d.push(byte) {
                got = Some(r.map(|f| (f.kind, f.seq, f.payload().to_vec())));
            }
        }
        prop_assert_eq!(got, Some(Ok((7, 1, vec![1, 2, 3]))));
        prop_assert!(n >= HEADER_LEN + 2);
    }

    /// Whatever the request (NaN, ±inf, huge or ordinary values, feet anywhere), a plan the
    /// planners hand out has every number in it finite; the rest are refused with an error.
    #[test]
    fn the_planner_never_returns_a_non_finite_plan(
        v in prop::array::uniform16(prop_oneof![
            30 => -1.0..1.0f64,
            1 => any::<f64>(),
            1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, -f64::INFINITY, 1e300, -1e300, 1e5]),
        ]),
        swing_left in any::<bool>(),
        mode in 0u8..3,
    ) {
        let axis = |o: usize| AxisState {
            com_m: v[o] * 0.1,
            com_vel_mps: v[o + 1],
            cop_m: v[o + 2] * 0.1,
            force_n: v[o + 3] * 100.0,
        };
        let req = PlanRequest {
            state: LipmState { x: axis(0), y: axis(4) },
            left_foot_m: [v[8] * 0.1, 0.1 + v[9] * 0.1],
            right_foot_m: [v[10] * 0.1, -0.1 + v[11] * 0.1],
            swing: if swing_left { Side::Left } else { Side::Right },
            step_ref_m: [v[12] * 0.3, v[13] * 0.3],
            mode: [StepMode::NoStep, StepMode::Step, StepMode::Landed][usize::from(mode)],
            region: StepRegion::Side,
            elapsed_s: v[14].abs() * 0.5,
        };
        if let Ok(p) = StepPlanner::<f64>::new().plan(&req) {
            let all = p.footstep_m.iter().chain(p.cop_m.iter().flatten()).chain(p.com_m.iter().flatten())
                .chain(p.com_vel_mps.iter().flatten()).chain(p.decision.iter().flatten()).chain(&p.objective);
            for x in all {
                prop_assert!(x.is_finite(), "{:?}", p);
            }
        }
        if let Ok(p) = StepPlanner2::<f64>::new().plan(&req) {
            let all = p.footstep_m.iter().chain(p.second_footstep_m.iter().flatten())
                .chain(p.cop_m.iter().flatten()).chain(p.com_m.iter().flatten()).chain(&p.objective);
            for x in all {
                prop_assert!(x.is_finite(), "{:?}", p);
            }
        }
    }
}
