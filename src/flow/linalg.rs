//! Small dense f64 linear algebra on row-major `n x n` matrices, for the invertible 1x1 maps:
//! their exact folding at export (`W = P L U` and its inverse, from a step's parameters) and
//! their initialisation in training (the QR decomposition of a random matrix by Householder
//! reflections, and the LU decomposition with partial pivoting of its orthogonal factor).

use crate::flow::params::StepParams;

/// `W = P L U` with `L = l (strict lower) + I`, `U = u (strict upper) + diag(sign exp(log_s))`.
pub fn lu_weight(step: &StepParams) -> Vec<f64> {
    let n = step.log_s.len();
    let (l, u) = triangles(step);
    let mut lu = vec![0f64; n * n];
    for i in 0..n {
        for j in 0..n {
            lu[i * n + j] = (0..=i.min(j)).map(|k| l[i * n + k] * u[k * n + j]).sum();
        }
    }
    // (P M)[i] = M[perm[i]]
    let mut w = vec![0f64; n * n];
    for i in 0..n {
        w[i * n..(i + 1) * n].copy_from_slice(&lu[step.perm[i] * n..(step.perm[i] + 1) * n]);
    }
    w
}

/// `W^-1 = U^-1 L^-1 P^T`, by triangular solves in f64.
pub fn lu_inverse(step: &StepParams) -> Vec<f64> {
    let n = step.log_s.len();
    let (l, u) = triangles(step);
    // P^T: column perm[i] of row... (P^T)[j][i] = P[i][j] = [j == perm[i]]
    let mut m = vec![0f64; n * n];
    for i in 0..n {
        m[step.perm[i] * n + i] = 1.0;
    }
    // Solve L Y = M (unit lower), column by column in place.
    for c in 0..n {
        for i in 0..n {
            let s: f64 = (0..i).map(|k| l[i * n + k] * m[k * n + c]).sum();
            m[i * n + c] -= s;
        }
        for i in (0..n).rev() {
            let s: f64 = (i + 1..n).map(|k| u[i * n + k] * m[k * n + c]).sum();
            m[i * n + c] = (m[i * n + c] - s) / u[i * n + i];
        }
    }
    m
}

fn triangles(step: &StepParams) -> (Vec<f64>, Vec<f64>) {
    let n = step.log_s.len();
    let mut l = vec![0f64; n * n];
    let mut u = vec![0f64; n * n];
    for i in 0..n {
        for j in 0..n {
            if j < i {
                l[i * n + j] = step.l[i * n + j] as f64;
            } else if j > i {
                u[i * n + j] = step.u[i * n + j] as f64;
            }
        }
        l[i * n + i] = 1.0;
        u[i * n + i] = step.sign_s[i] as f64 * (step.log_s[i] as f64).exp();
    }
    (l, u)
}

/// The orthogonal factor `Q` of `a = Q R` (Householder reflections), `n x n`.
pub fn qr_q(a: &[f64], n: usize) -> Vec<f64> {
    assert_eq!(a.len(), n * n);
    let mut r = a.to_vec();
    // Q accumulated as the product of the reflections, starting from I.
    let mut q = vec![0f64; n * n];
    for i in 0..n {
        q[i * n + i] = 1.0;
    }
    let mut v = vec![0f64; n];
    for k in 0..n.saturating_sub(1) {
        let norm: f64 = (k..n)
            .map(|i| r[i * n + k] * r[i * n + k])
            .sum::<f64>()
            .sqrt();
        if norm == 0.0 {
            continue;
        }
        let alpha = if r[k * n + k] > 0.0 { -norm } else { norm };
        for i in 0..n {
            v[i] = if i < k { 0.0 } else { r[i * n + k] };
        }
        v[k] -= alpha;
        let vnorm2: f64 = (k..n).map(|i| v[i] * v[i]).sum();
        if vnorm2 == 0.0 {
            continue;
        }
        // R <- H R, H = I - 2 v v^T / (v^T v)
        for j in 0..n {
            let dot: f64 = (k..n).map(|i| v[i] * r[i * n + j]).sum();
            let f = 2.0 * dot / vnorm2;
            for i in k..n {
                r[i * n + j] -= f * v[i];
            }
        }
        // Q <- Q H
        for i in 0..n {
            let dot: f64 = (k..n).map(|j| q[i * n + j] * v[j]).sum();
            let f = 2.0 * dot / vnorm2;
            for j in k..n {
                q[i * n + j] -= f * v[j];
            }
        }
    }
    q
}

/// `a = P L U` with partial pivoting: returns `(perm, l, u)` where row `i` of `P` has its 1 in
/// column `perm[i]` (the convention of [`StepParams::perm`]), `l` is unit
/// lower triangular and `u` upper triangular (both full `n x n`).
pub fn lu_pivot(a: &[f64], n: usize) -> (Vec<usize>, Vec<f64>, Vec<f64>) {
    assert_eq!(a.len(), n * n);
    let mut m = a.to_vec();
    // rows[i] = the row of `a` that ends up in row i of (P_r a) = L U.
    let mut rows: Vec<usize> = (0..n).collect();
    for k in 0..n {
        let p = (k..n)
            .max_by(|&x, &y| m[x * n + k].abs().total_cmp(&m[y * n + k].abs()))
            .unwrap();
        if p != k {
            for j in 0..n {
                m.swap(k * n + j, p * n + j);
            }
            rows.swap(k, p);
        }
        let piv = m[k * n + k];
        if piv == 0.0 {
            continue;
        }
        for i in k + 1..n {
            let f = m[i * n + k] / piv;
            m[i * n + k] = f;
            for j in k + 1..n {
                m[i * n + j] -= f * m[k * n + j];
            }
        }
    }
    let mut l = vec![0f64; n * n];
    let mut u = vec![0f64; n * n];
    for i in 0..n {
        for j in 0..n {
            if j < i {
                l[i * n + j] = m[i * n + j];
            } else {
                u[i * n + j] = m[i * n + j];
            }
        }
        l[i * n + i] = 1.0;
    }
    // P_r a = L U with P_r[i][rows[i]] = 1, so a = P_r^T L U: P = P_r^T has
    // P[rows[i]][i] = 1, i.e. perm[rows[i]] = i.
    let mut perm = vec![0usize; n];
    for (i, &r) in rows.iter().enumerate() {
        perm[r] = i;
    }
    (perm, l, u)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matmul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
        let mut c = vec![0f64; n * n];
        for i in 0..n {
            for k in 0..n {
                for j in 0..n {
                    c[i * n + j] += a[i * n + k] * b[k * n + j];
                }
            }
        }
        c
    }

    #[test]
    fn qr_and_lu_reconstruct() {
        let n = 7;
        let mut rng = stylegestures_runtime::rng::Pcg32::new(3);
        let mut spare = None;
        let a: Vec<f64> = (0..n * n).map(|_| rng.normal(&mut spare) as f64).collect();
        let q = qr_q(&a, n);
        // Q^T Q = I
        let mut qt = vec![0f64; n * n];
        for i in 0..n {
            for j in 0..n {
                qt[j * n + i] = q[i * n + j];
            }
        }
        let qtq = matmul(&qt, &q, n);
        for i in 0..n {
            for j in 0..n {
                let e = if i == j { 1.0 } else { 0.0 };
                assert!((qtq[i * n + j] - e).abs() < 1e-12);
            }
        }
        let (perm, l, u) = lu_pivot(&q, n);
        let lu = matmul(&l, &u, n);
        for i in 0..n {
            for j in 0..n {
                assert!((lu[perm[i] * n + j] - q[i * n + j]).abs() < 1e-12);
            }
        }
        let mut sorted = perm.clone();
        sorted.sort();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>());
    }
}
