//! The footprint volumes V(z) of a reduced large-strain model ([`crate::reduced`]) as a
//! polynomial in the loads, fitted to the model's values and Jacobians over its range, so the
//! bladders' integrator reads the tissue in microseconds instead of a Newton solve (the
//! lumped model's speed).
//!
//! `V_k(z) = sum_j C_kj z_j + sum_t c_kt prod_i x_i^e_ti` with C the model's compliance at rest
//! (symmetrised), `x = z / range` in `[0, 1]^n` and every monomial of total degree 2 to d: at a
//! vanishing load the surface is the linear tissue exactly. The coefficients are the
//! least-squares fit, by QR, of the values and of `range dV/dz` less their linear part at points
//! spread over the box: its corners on the axes (each footprint alone at the top, all at the
//! top) and a Halton sequence inside. The fit is checked against the model at further points
//! of the same sequence, and that error is reported with it.

use faer::Mat;
use faer::linalg::solvers::SolveLstsq;

/// A fitted response surface.
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseSurface {
    n: usize,
    /// Quantities per load vector: n volumes, or m reduced coordinates.
    outputs: usize,
    range_pa: f64,
    degree: usize,
    /// Each monomial's exponent per load.
    exponents: Vec<Vec<u8>>,
    /// outputs x terms, row-major.
    coefficients: Vec<f64>,
    /// The derivative at rest (the compliance, m^3/Pa), outputs x n.
    linear: Vec<f64>,
    /// The evaluation table: every monomial of degree 0 to d in graded order, each its
    /// parent's value times one load, (parent, load); entry 0 is the constant.
    table: Vec<(u32, u8)>,
    /// Each term's entry in the table.
    term_at: Vec<u32>,
    /// Each term's derivatives: per nonzero factor (load, power, the table entry of the
    /// monomial with that power one lower).
    lower: Vec<Vec<(u8, u8, u32)>>,
    /// The coefficients term by term, terms x outputs.
    by_term: Vec<f64>,
}

/// One sample of the model: loads, volumes, Jacobian (row-major n x n).
pub type Sample = (Vec<f64>, Vec<f64>, Vec<f64>);

/// Every exponent vector over n loads of total degree 2 to d, in graded order.
fn monomials(n: usize, degree: usize) -> Vec<Vec<u8>> {
    every_monomial(n, degree)
        .into_iter()
        .filter(|e| e.iter().map(|&x| x as usize).sum::<usize>() >= 2)
        .collect()
}

/// Every exponent vector over n loads of total degree at most d, in graded order.
fn every_monomial(n: usize, degree: usize) -> Vec<Vec<u8>> {
    let mut out = vec![vec![0u8; n]];
    for d in 1..=degree {
        // Those of degree d: extend those of degree d - 1 by one more power of a load at
        // or after their last nonzero one (each once).
        let previous: Vec<Vec<u8>> = out
            .iter()
            .filter(|e| e.iter().map(|&x| x as usize).sum::<usize>() == d - 1)
            .cloned()
            .collect();
        for e in previous {
            let last = e.iter().rposition(|&x| x > 0).unwrap_or(0);
            for i in last..n {
                let mut f = e.clone();
                f[i] += 1;
                out.push(f);
            }
        }
    }
    out
}

/// The first `n` primes, by trial division (a sleeve has at most 64 bladders: 311 is the
/// 64th).
fn first_primes(n: usize) -> Vec<usize> {
    let mut primes: Vec<usize> = Vec::with_capacity(n);
    let mut candidate = 2;
    while primes.len() < n {
        if primes
            .iter()
            .take_while(|&&p| p * p <= candidate)
            .all(|&p| candidate % p != 0)
        {
            primes.push(candidate);
        }
        candidate += 1;
    }
    primes
}

/// The k-th point of the Halton sequence in n dimensions (bases the first n primes: a base
/// shared by two dimensions would repeat one coordinate in the other at every point, and a
/// fit over them would be rank-deficient).
pub fn halton(k: usize, n: usize) -> Vec<f64> {
    (first_primes(n).into_iter())
        .map(|base| {
            let (mut f, mut r, mut j) = (1.0, 0.0, k + 1);
            while j > 0 {
                f /= base as f64;
                r += f * (j % base) as f64;
                j /= base;
            }
            r
        })
        .collect()
}

impl ResponseSurface {
    /// Monomials of degree at most `degree` over n loads.
    pub fn terms(n: usize, degree: usize) -> usize {
        monomials(n, degree).len()
    }

    /// The fitting points in load units for n footprints and range: rest, each footprint alone
    /// at the top, all at the top, then `interior` Halton points (skipping `skip` of them: a
    /// check takes a later stretch of the same sequence).
    pub fn points(n: usize, range_pa: f64, interior: usize, skip: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        if skip == 0 {
            for k in 0..n {
                let mut z = vec![0.0; n];
                z[k] = range_pa;
                out.push(z);
            }
            out.push(vec![range_pa; n]);
        }
        for k in skip..skip + interior {
            out.push(halton(k, n).iter().map(|x| x * range_pa).collect());
        }
        out
    }

    /// Fit the surface of `degree` to samples of the model whose compliance at rest is
    /// `linear` (n x n, symmetrised here).
    pub fn fit(
        n: usize,
        range_pa: f64,
        degree: usize,
        linear: &[f64],
        samples: &[Sample],
    ) -> ResponseSurface {
        let linear: Vec<f64> = (0..n * n)
            .map(|ij| 0.5 * (linear[ij] + linear[(ij % n) * n + ij / n]))
            .collect();
        Self::fit_outputs(n, n, range_pa, degree, linear, samples)
    }

    /// The same for any `outputs` quantities of the n loads (a sample's values and its
    /// outputs x n derivatives), `linear` their derivative at rest (outputs x n, as given):
    /// the reduced coordinates q(z) of a reduced model, whose stress a vein's stations read.
    pub fn fit_outputs(
        n: usize,
        outputs: usize,
        range_pa: f64,
        degree: usize,
        linear: Vec<f64>,
        samples: &[Sample],
    ) -> ResponseSurface {
        let exponents = monomials(n, degree);
        let table = Table::new(n, degree, &exponents);
        let t = exponents.len();
        let rows = samples.len() * (n + 1);
        // Rows: each sample's value, then its n derivatives times the range.
        let mut a = Mat::<f64>::zeros(rows, t);
        let mut b = Mat::<f64>::zeros(rows, outputs);
        let (mut basis, mut grad) = (vec![0.0; t], vec![0.0; t * n]);
        for (s, (z, v, j)) in samples.iter().enumerate() {
            let x: Vec<f64> = z.iter().map(|zi| zi / range_pa).collect();
            evaluate_basis(&exponents, &x, &mut basis, Some(&mut grad));
            let r0 = s * (n + 1);
            for c in 0..t {
                a[(r0, c)] = basis[c];
                for i in 0..n {
                    a[(r0 + 1 + i, c)] = grad[c * n + i];
                }
            }
            for k in 0..outputs {
                let cz: f64 = (0..n).map(|i| linear[k * n + i] * z[i]).sum();
                b[(r0, k)] = v[k] - cz;
                for i in 0..n {
                    b[(r0 + 1 + i, k)] = (j[k * n + i] - linear[k * n + i]) * range_pa;
                }
            }
        }
        let x = a.qr().solve_lstsq(&b);
        let mut coefficients = vec![0.0; outputs * t];
        for k in 0..outputs {
            for c in 0..t {
                coefficients[k * t + c] = x[(c, k)];
            }
        }
        ResponseSurface {
            n,
            outputs,
            range_pa,
            degree,
            table: table.table,
            term_at: table.term_at,
            lower: table.lower,
            by_term: (0..t * outputs)
                .map(|tk| coefficients[(tk % outputs) * t + tk / outputs])
                .collect(),
            exponents,
            coefficients,
            linear,
        }
    }

    /// Quantities it gives (n for the volumes).
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// Its total degree.
    pub fn degree(&self) -> usize {
        self.degree
    }

    /// Monomials.
    pub fn len(&self) -> usize {
        self.exponents.len()
    }

    /// True if it has no terms (never: the constant is one).
    pub fn is_empty(&self) -> bool {
        self.exponents.is_empty()
    }

    /// The load range's top, Pa.
    pub fn range_pa(&self) -> f64 {
        self.range_pa
    }

    /// Volumes at loads z, m^3, and (if asked) dV/dz, row-major, m^3/Pa. The integrator's
    /// inner loop: one product per monomial from the table, one lookup per derivative.
    pub fn evaluate(&self, z: &[f64], volumes: &mut [f64], jacobian: Option<&mut [f64]>) {
        self.evaluate_parts(z, Some(volumes), jacobian);
    }

    /// dV/dz at loads z alone, row-major, m^3/Pa.
    pub fn jacobian(&self, z: &[f64], jacobian: &mut [f64]) {
        self.evaluate_parts(z, None, Some(jacobian));
    }

    fn evaluate_parts(&self, z: &[f64], volumes: Option<&mut [f64]>, jacobian: Option<&mut [f64]>) {
        let (n, outputs) = (self.n, self.outputs);
        // The table on the stack for the sizes a sleeve has (six bands at degree 4: 210).
        let mut stack = [0.0f64; 256];
        let mut heap;
        let mono: &mut [f64] = if self.table.len() <= stack.len() {
            &mut stack[..self.table.len()]
        } else {
            heap = vec![0.0; self.table.len()];
            &mut heap
        };
        // x = z / range once per load: a division per monomial was a third of an evaluation's
        // time (divisions do not pipeline as products do).
        let mut x_stack = [0.0f64; 16];
        let x_heap: Vec<f64>;
        let x: &[f64] = if n <= x_stack.len() {
            for (xi, zi) in x_stack.iter_mut().zip(z) {
                *xi = zi / self.range_pa;
            }
            &x_stack[..n]
        } else {
            x_heap = z.iter().map(|zi| zi / self.range_pa).collect();
            &x_heap
        };
        mono[0] = 1.0;
        for j in 1..self.table.len() {
            let (parent, load) = self.table[j];
            mono[j] = mono[parent as usize] * x[load as usize];
        }
        if let Some(v) = volumes {
            for k in 0..outputs {
                v[k] = (0..n).map(|i| self.linear[k * n + i] * z[i]).sum();
            }
            // Term by term into the outputs held in registers, each output's sum in the terms'
            // order (the integrator's inner loop: a sleeve's bladders in one pass, so the
            // sums' additions overlap; more outputs, the reduced coordinates, four at a time).
            match outputs {
                1 => self.accumulate::<1>(mono, 0, v),
                2 => self.accumulate::<2>(mono, 0, v),
                3 => self.accumulate::<3>(mono, 0, v),
                4 => self.accumulate::<4>(mono, 0, v),
                5 => self.accumulate::<5>(mono, 0, v),
                6 => self.accumulate::<6>(mono, 0, v),
                7 => self.accumulate::<7>(mono, 0, v),
                8 => self.accumulate::<8>(mono, 0, v),
                _ => {
                    for k0 in (0..outputs).step_by(4) {
                        if k0 + 4 <= outputs {
                            self.accumulate::<4>(mono, k0, &mut v[k0..k0 + 4]);
                        } else {
                            for k in k0..outputs {
                                self.accumulate::<1>(mono, k, &mut v[k..k + 1]);
                            }
                        }
                    }
                }
            }
        }
        let Some(jac) = jacobian else {
            return;
        };
        jac.copy_from_slice(&self.linear);
        let per_pa = 1.0 / self.range_pa;
        for (t, lower) in self.lower.iter().enumerate() {
            let c = &self.by_term[t * outputs..(t + 1) * outputs];
            for &(i, e, below) in lower {
                let g = e as f64 * mono[below as usize] * per_pa;
                for k in 0..outputs {
                    jac[k * n + i as usize] += c[k] * g;
                }
            }
        }
    }

    /// Adds every term's contribution to outputs k0..k0 + K (`v`, K of them) at the monomial
    /// values `mono`.
    #[inline(always)]
    fn accumulate<const K: usize>(&self, mono: &[f64], k0: usize, v: &mut [f64]) {
        let outputs = self.outputs;
        // Two sums per output, the even terms' and the odd terms': each addition waits for
        // the one before it in its sum, so two halve the chain (the inner loop's bound).
        let (mut even, mut odd) = ([0.0; K], [0.0; K]);
        even.copy_from_slice(v);
        let pairs = self.term_at.len() / 2;
        for p in 0..pairs {
            let (t, u) = (2 * p, 2 * p + 1);
            let (a, b) = (
                mono[self.term_at[t] as usize],
                mono[self.term_at[u] as usize],
            );
            let ct = &self.by_term[t * outputs + k0..t * outputs + k0 + K];
            let cu = &self.by_term[u * outputs + k0..u * outputs + k0 + K];
            for j in 0..K {
                even[j] += ct[j] * a;
                odd[j] += cu[j] * b;
            }
        }
        if self.term_at.len() % 2 == 1 {
            let t = self.term_at.len() - 1;
            let a = mono[self.term_at[t] as usize];
            let ct = &self.by_term[t * outputs + k0..t * outputs + k0 + K];
            for j in 0..K {
                even[j] += ct[j] * a;
            }
        }
        for j in 0..K {
            v[j] = even[j] + odd[j];
        }
    }
}

/// [`ResponseSurface`]'s evaluation table over every monomial of degree 0 to d.
struct Table {
    table: Vec<(u32, u8)>,
    term_at: Vec<u32>,
    lower: Vec<Vec<(u8, u8, u32)>>,
}

impl Table {
    fn new(n: usize, degree: usize, terms: &[Vec<u8>]) -> Table {
        let every = every_monomial(n, degree);
        let index: std::collections::HashMap<&[u8], u32> = (every.iter().enumerate())
            .map(|(j, e)| (e.as_slice(), j as u32))
            .collect();
        let one_lower = |e: &[u8], i: usize| {
            let mut f = e.to_vec();
            f[i] -= 1;
            index[f.as_slice()]
        };
        let table = (every.iter())
            .map(|e| match e.iter().rposition(|&x| x > 0) {
                None => (0, 0),
                Some(i) => (one_lower(e, i), i as u8),
            })
            .collect();
        let term_at = terms.iter().map(|e| index[e.as_slice()]).collect();
        let lower = (terms.iter())
            .map(|e| {
                (e.iter().enumerate())
                    .filter(|(_, p)| **p > 0)
                    .map(|(i, p)| (i as u8, *p, one_lower(e, i)))
                    .collect()
            })
            .collect();
        Table {
            table,
            term_at,
            lower,
        }
    }
}

/// Each monomial at x and (if asked) its gradient in x (terms x n, row-major).
fn evaluate_basis(exponents: &[Vec<u8>], x: &[f64], basis: &mut [f64], grad: Option<&mut [f64]>) {
    let n = x.len();
    let degree = exponents
        .iter()
        .flat_map(|e| e.iter())
        .fold(0usize, |a, &b| a.max(b as usize));
    // powers[i][p] = x_i^p.
    let powers: Vec<Vec<f64>> = x
        .iter()
        .map(|&xi| {
            let mut p = vec![1.0; degree + 1];
            for d in 1..=degree {
                p[d] = p[d - 1] * xi;
            }
            p
        })
        .collect();
    for (s, e) in exponents.iter().enumerate() {
        basis[s] = (0..n).map(|i| powers[i][e[i] as usize]).product();
    }
    if let Some(grad) = grad {
        for (s, e) in exponents.iter().enumerate() {
            for i in 0..n {
                grad[s * n + i] = if e[i] == 0 {
                    0.0
                } else {
                    e[i] as f64
                        * (0..n)
                            .map(|l| {
                                let p = if l == i { e[l] - 1 } else { e[l] };
                                powers[l][p as usize]
                            })
                            .product::<f64>()
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sleeve of 64 bladders (the most `bladders.count` allows) gets 64 distinct bases: the
    /// 17th is 59 and the 64th 311 (tables of primes), and no coordinate of the first 200
    /// points repeats another's at every point (with 16 bases, the 17th repeated the 1st).
    #[test]
    fn every_dimension_of_the_sequence_has_its_own_base() {
        let primes = first_primes(64);
        assert_eq!((primes[15], primes[16], primes[63]), (53, 59, 311));
        let points: Vec<Vec<f64>> = (0..200).map(|k| halton(k, 64)).collect();
        for i in 0..64 {
            for j in 0..i {
                assert!(
                    points.iter().any(|p| p[i] != p[j]),
                    "dimensions {i} and {j} coincide"
                );
            }
        }
        // The one-dimensional sequence in base 2, by hand: 1/2, 1/4, 3/4, 1/8.
        let base2: Vec<f64> = (0..4).map(|k| halton(k, 1)[0]).collect();
        assert_eq!(base2, [0.5, 0.25, 0.75, 0.125]);
    }

    /// Counting: C(n + d, d) monomials of degree at most d, each once; 1 + n of them below 2.
    #[test]
    fn the_monomials_are_all_those_of_bounded_degree_once() {
        for (n, d) in [(1, 3), (3, 2), (6, 4)] {
            let m = every_monomial(n, d);
            let binom = (1..=d).fold(1usize, |acc, i| acc * (n + i) / i);
            assert_eq!(m.len(), binom, "n {n} d {d}");
            assert_eq!(monomials(n, d).len(), binom - 1 - n);
            let mut sorted = m.clone();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), m.len());
        }
    }

    /// The samples a fit takes: `truth`'s values and Jacobians at the first 20 points of the
    /// box's sequence.
    fn samples_of(
        n: usize,
        range: f64,
        truth: impl Fn(&[f64]) -> (Vec<f64>, Vec<f64>),
    ) -> Vec<Sample> {
        (ResponseSurface::points(n, range, 20, 0).into_iter())
            .map(|z| {
                let (v, j) = truth(&z);
                (z, v, j)
            })
            .collect()
    }

    /// A polynomial of the surface's degree is fitted exactly, values and Jacobian, at points
    /// it was not fitted at.
    #[test]
    fn a_polynomial_of_its_degree_is_reproduced() {
        let n = 3;
        let range = 2e4;
        let truth = |z: &[f64]| -> (Vec<f64>, Vec<f64>) {
            let x: Vec<f64> = z.iter().map(|v| v / range).collect();
            let v = vec![
                2.0 * x[0] + x[2] - x[1] * x[2] + 0.5 * x[0].powi(3),
                x[1] * x[1] - 3.0 * x[0] * x[1] * x[2],
                0.25 * x[2].powi(3) + x[0],
            ];
            let j = vec![
                2.0 + 1.5 * x[0] * x[0],
                -x[2],
                1.0 - x[1],
                -3.0 * x[1] * x[2],
                2.0 * x[1] - 3.0 * x[0] * x[2],
                -3.0 * x[0] * x[1],
                1.0,
                0.0,
                0.75 * x[2] * x[2],
            ]
            .into_iter()
            .map(|d| d / range)
            .collect();
            (v, j)
        };
        let samples = samples_of(n, range, truth);
        // The linear part, dV/dz at rest (symmetric, as a compliance is).
        let linear = truth(&[0.0; 3]).1;
        let surface = ResponseSurface::fit(n, range, 3, &linear, &samples);
        for z in ResponseSurface::points(n, range, 10, 100) {
            let (v, j) = truth(&z);
            let (mut vs, mut js) = (vec![0.0; n], vec![0.0; n * n]);
            surface.evaluate(&z, &mut vs, Some(&mut js));
            for k in 0..n {
                assert!((vs[k] - v[k]).abs() < 1e-12, "{vs:?} {v:?}");
            }
            for i in 0..n * n {
                assert!((js[i] - j[i]).abs() * range < 1e-11, "{js:?} {j:?}");
            }
            let mut alone = vec![0.0; n * n];
            surface.jacobian(&z, &mut alone);
            assert_eq!(alone, js);
        }
    }

    /// Many outputs (the reduced coordinates' surface) and a sleeve's six: each output its
    /// own cubic in two loads, fitted exactly and read back at points it was not fitted at,
    /// through the evaluation's register-blocked sums (one pass up to eight outputs, four at
    /// a time and the rest one by one beyond).
    #[test]
    fn every_output_of_a_wide_surface_is_reproduced() {
        let (n, range) = (2, 3e4);
        for outputs in [6, 11] {
            let coefficient = |k: usize, c: usize| ((k * 5 + c * 3) % 7) as f64 - 3.0;
            let truth = |z: &[f64]| -> (Vec<f64>, Vec<f64>) {
                let x = [z[0] / range, z[1] / range];
                let mut v = Vec::new();
                let mut j = Vec::new();
                for k in 0..outputs {
                    let (a, b, c) = (coefficient(k, 0), coefficient(k, 1), coefficient(k, 2));
                    v.push(a * x[0] * x[0] + b * x[0] * x[1] + c * x[1].powi(3));
                    j.push((2.0 * a * x[0] + b * x[1]) / range);
                    j.push((b * x[0] + 3.0 * c * x[1] * x[1]) / range);
                }
                (v, j)
            };
            let samples = samples_of(n, range, truth);
            let surface = ResponseSurface::fit_outputs(
                n,
                outputs,
                range,
                3,
                vec![0.0; outputs * n],
                &samples,
            );
            for z in ResponseSurface::points(n, range, 10, 100) {
                let (v, _) = truth(&z);
                let mut vs = vec![0.0; outputs];
                surface.evaluate(&z, &mut vs, None);
                // 1.6e-15 at most measured (values of order 1), held to 5e-15.
                for k in 0..outputs {
                    assert!(
                        (vs[k] - v[k]).abs() < 5e-15,
                        "{outputs} outputs, {k}: {vs:?} {v:?}"
                    );
                }
            }
        }
    }
}
