//! The dual active-set QP on arbitrary small problems (4 variables, 6 rows). With any data
//! (NaN, ±inf, huge) the solver returns a status and a finite iterate; on bounded data an
//! Optimal answer satisfies the KKT conditions.
#![no_main]

use firmware::mpc::qp::{DualActiveSet, Problem, Settings, Status, inverse_cholesky};
use fuzz::Bytes;
use libfuzzer_sys::fuzz_target;

const N: usize = 4;
const M: usize = 6;

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data);
    let wild = b.u8() < 64;
    let v = |b: &mut Bytes<'_>| if wild { b.value(10.0) } else { b.small(10.0) };
    // H = L Lᵀ + I/4 from a random lower-triangular L: positive definite by construction.
    let mut l = [[0.0f64; N]; N];
    for i in 0..N {
        for j in 0..=i {
            l[i][j] = b.small(2.0);
        }
    }
    let mut h = [[0.0f64; N]; N];
    for i in 0..N {
        for j in 0..N {
            h[i][j] =
                (0..N).map(|k| l[i][k] * l[j][k]).sum::<f64>() + if i == j { 0.25 } else { 0.0 };
        }
    }
    let f: [f64; N] = [(); N].map(|_| v(&mut b));
    let a: [[f64; N]; M] = [(); M].map(|_| [(); N].map(|_| v(&mut b)));
    let rhs: [f64; M] = [(); M].map(|_| v(&mut b));
    let Some(j0) = inverse_cholesky(&h) else {
        return;
    };
    let p = Problem::dense(&h, &j0, &f, &a, &rhs);
    let s = DualActiveSet::<f64, N, M>::new().solve(&p, &Settings::default());
    assert!(s.x.iter().all(|x| x.is_finite()), "{s:?}");
    if wild || s.status != Status::Optimal {
        return;
    }
    // KKT on bounded data (|entries| ≤ 10, H's eigenvalues ≥ 1/4): stationarity
    // Hx + f + Aᵀλ = 0, λ ≥ 0, Ax ≤ b, λᵢ(aᵢᵀx − bᵢ) = 0, each relative to the data's scale.
    let scale = 1.0
        + s.x.iter().fold(0.0f64, |m, x| m.max(x.abs()))
        + s.multipliers.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for i in 0..N {
        let r = (0..N).map(|j| h[i][j] * s.x[j]).sum::<f64>()
            + f[i]
            + (0..M).map(|k| a[k][i] * s.multipliers[k]).sum::<f64>();
        assert!(r.abs() <= 1e-7 * scale * 40.0, "stationarity {r:e}: {s:?}");
    }
    for k in 0..M {
        let slack = (0..N).map(|j| a[k][j] * s.x[j]).sum::<f64>() - rhs[k];
        assert!(s.multipliers[k] >= 0.0, "{s:?}");
        assert!(
            slack <= 1e-7 * scale * 40.0,
            "row {k} violated by {slack:e}: {s:?}"
        );
        assert!(
            (s.multipliers[k] * slack).abs() <= 1e-7 * scale * scale * 40.0,
            "complementarity: {s:?}"
        );
    }
});
