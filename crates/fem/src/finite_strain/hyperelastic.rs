//! Hyperelastic materials for the large-strain tissue (docs/model.md section 7): the strain energy per unit
//! reference volume W(F), the first Piola-Kirchhoff stress P = dW/dF and the tangent
//! A = dP/dF, for the total-Lagrangian elements to come.
//!
//! One trait, [`HyperelasticMaterial`], is what an element needs of a material. Materials
//! whose energy is a function of the invariants I1 = tr C, I2 = (I1^2 - tr C^2) / 2 and
//! J = det F (C = F^T F) implement [`InvariantEnergy`] instead: W and its first and second
//! partial derivatives in (I1, I2, J). The chain rule to P and A is then written once, in
//! [`InvariantEnergy`]'s blanket implementation, for every such material:
//!
//! - dI1/dF = 2 F, d2I1/dF_iJ dF_kL = 2 d_ik d_JL;
//! - dI2/dF = 2 (I1 F - F C), d2I2/dF_iJ dF_kL = 2 (2 F_kL F_iJ + I1 d_ik d_JL - d_ik C_LJ
//!   - F_iL F_kJ - B_ik d_JL), with B = F F^T;
//! - dJ/dF = J F^-T, d2J/dF_iJ dF_kL = J (F^-T_iJ F^-T_kL - F^-1_Jk F^-1_Li).
//!
//! Each material reduces to the linear material of the same E and nu at small strain
//! ([`NeoHookean::from_linear`], [`MooneyRivlin::from_linear`]); the tests check it, and P and
//! A against finite differences of W and P, frame indifference, and closed forms.

use crate::error::FemError;
use crate::small_strain::element::Material;
use cuffsim_mesh::p2::{det3, inv3};

/// A 3 x 3 matrix, row-major: `m[i][j]`.
pub type Mat3 = [[f64; 3]; 3];

/// The tangent dP_iJ / dF_kL, stored as `a[3 i + J][3 k + L]`.
pub type Tangent = [[f64; 9]; 9];

/// What a study, a report and a cache key need of a material law, besides its mechanics: its
/// name, its constants and the linear material it reduces to at small strain.
pub trait MaterialLaw: Send + Sync + std::fmt::Debug {
    /// Its name as a study file writes it: `neo_hookean`, `mooney_rivlin`, `ogden`.
    fn name(&self) -> &'static str;
    /// Its constants, named as in the study file (`mu`, `c10`, `kappa`, `mu_1`, `alpha_1`,
    /// ...), in Pa where they are moduli.
    fn constants(&self) -> Vec<(String, f64)>;
    /// The linear material it is at small strain (the same initial shear and bulk moduli).
    fn small_strain(&self) -> Material;
    /// Refuse constants outside the law's range.
    fn check(&self) -> Result<(), FemError>;
    /// The volumetric measure g(J) of the law's own volumetric term, which the mixed form's
    /// pressure is conjugate to ([`crate::finite_strain::tet::tet10_mixed`]): ln J for FEBio's
    /// neo-Hookean, J - 1 for the split laws.
    fn volume_measure(&self) -> VolumeMeasure {
        VolumeMeasure::JMinusOne
    }
    /// The same law with the initial shear and bulk moduli of `m`: its shape (c01's share of
    /// the shear modulus, the Ogden exponents and the ratios of their mu_p) kept.
    fn with_small_strain(&self, m: &Material) -> std::sync::Arc<dyn HyperelasticMaterial>;
}

/// A volumetric measure g(J), with g(1) = 0 and g'(1) = 1 (so g = tr eps at small strain).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VolumeMeasure {
    /// g = ln J.
    LnJ,
    /// g = J - 1.
    JMinusOne,
}

impl VolumeMeasure {
    /// g(J), g'(J), g''(J).
    pub fn eval(self, j: f64) -> [f64; 3] {
        match self {
            VolumeMeasure::LnJ => [j.ln(), 1.0 / j, -1.0 / (j * j)],
            VolumeMeasure::JMinusOne => [j - 1.0, 1.0, 0.0],
        }
    }
}

/// The bulk modulus kappa = E / (3 (1 - 2 nu)) of a linear material, Pa.
pub fn bulk_modulus(m: &Material) -> f64 {
    m.youngs_modulus_pa / (3.0 * (1.0 - 2.0 * m.poisson_ratio))
}

/// What a finite-strain element needs of its material.
pub trait HyperelasticMaterial: MaterialLaw {
    /// Strain energy per unit reference volume W(F), J/m^3 (Pa). `det F > 0` is the caller's
    /// to check: [`check_deformation`].
    fn energy(&self, f: &Mat3) -> f64;
    /// The first Piola-Kirchhoff stress P = dW/dF, Pa.
    fn first_piola(&self, f: &Mat3) -> Mat3;
    /// The tangent A = dP/dF, Pa.
    fn tangent(&self, f: &Mat3) -> Tangent;
    /// W, P and (with `with_tangent`, else zeros) A at once: what an element needs at a
    /// quadrature point. A law overrides it to do the work the three share once (the
    /// invariants, the eigen-decomposition); P and A are the two methods' to the bit, W theirs to
    /// rounding.
    fn evaluate(&self, f: &Mat3, with_tangent: bool) -> (f64, Mat3, Tangent) {
        let tangent = if with_tangent {
            self.tangent(f)
        } else {
            [[0.0; 9]; 9]
        };
        (self.energy(f), self.first_piola(f), tangent)
    }
    /// The Cauchy stress sigma = P F^T / J, Pa.
    fn cauchy(&self, f: &Mat3) -> Mat3 {
        let p = self.first_piola(f);
        let j = det3(f);
        let mut s = [[0.0; 3]; 3];
        for (i, row) in s.iter_mut().enumerate() {
            for (k, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|m| p[i][m] * f[k][m]).sum::<f64>() / j;
            }
        }
        s
    }
}

/// A material whose energy is W(I1, I2, J); see the module docs.
pub trait InvariantEnergy: MaterialLaw {
    /// W, its gradient (dW/dI1, dW/dI2, dW/dJ) and Hessian in (I1, I2, J).
    fn invariant_energy(&self, i1: f64, i2: f64, j: f64) -> (f64, [f64; 3], [[f64; 3]; 3]);
}

/// Refuse a deformation gradient that inverts or degenerates the material (det F <= 0).
pub fn check_deformation(f: &Mat3) -> Result<f64, FemError> {
    let j = det3(f);
    if j > 0.0 && j.is_finite() {
        Ok(j)
    } else {
        Err(FemError::Solver(format!(
            "the material inverts: det F = {j:.3e} (it must stay positive)"
        )))
    }
}

/// The invariants and their first and second derivatives in F, as the module docs give them.
struct Invariants {
    values: [f64; 3],
    gradients: [Mat3; 3],
    /// d2 I_a / dF dF, for I1, I2, J.
    hessians: [Tangent; 3],
}

/// The invariants, their gradients and the Hessians of those `decide` marks, given the
/// invariants' values (the others are left zero); with what `decide` returned beside them.
fn invariants<T>(f: &Mat3, decide: impl FnOnce([f64; 3]) -> ([bool; 3], T)) -> (Invariants, T) {
    let c = mul_tn(f, f);
    let b = mul_nt(f, f);
    let fc = mul(f, &c);
    let i1: f64 = (0..3).map(|i| c[i][i]).sum();
    let tr_c2: f64 = (0..3)
        .flat_map(|i| (0..3).map(move |k| (i, k)))
        .map(|(i, k)| c[i][k] * c[k][i])
        .sum();
    let i2 = 0.5 * (i1 * i1 - tr_c2);
    let j = det3(f);
    let finv = inv3(f, j);
    let fit = transpose(&finv);
    let (hessians_of, decided) = decide([i1, i2, j]);
    let mut gradients = [[[0.0; 3]; 3]; 3];
    for i in 0..3 {
        for m in 0..3 {
            gradients[0][i][m] = 2.0 * f[i][m];
            gradients[1][i][m] = 2.0 * (i1 * f[i][m] - fc[i][m]);
            gradients[2][i][m] = j * fit[i][m];
        }
    }
    let mut hessians = [[[0.0; 9]; 9]; 3];
    if hessians_of.iter().any(|h| *h) {
        let d = |a: usize, b: usize| if a == b { 1.0 } else { 0.0 };
        for (i, jj, k, l) in indices() {
            let (r, s) = (3 * i + jj, 3 * k + l);
            if hessians_of[0] {
                hessians[0][r][s] = 2.0 * d(i, k) * d(jj, l);
            }
            if hessians_of[1] {
                hessians[1][r][s] = 2.0
                    * (2.0 * f[k][l] * f[i][jj] + i1 * d(i, k) * d(jj, l)
                        - d(i, k) * c[l][jj]
                        - f[i][l] * f[k][jj]
                        - b[i][k] * d(jj, l));
            }
            if hessians_of[2] {
                hessians[2][r][s] = j * (fit[i][jj] * fit[k][l] - finv[jj][k] * finv[l][i]);
            }
        }
    }
    let out = Invariants {
        values: [i1, i2, j],
        gradients,
        hessians,
    };
    (out, decided)
}

/// Every (i, J, k, L) in 0..3.
fn indices() -> impl Iterator<Item = (usize, usize, usize, usize)> {
    (0..81).map(|n| (n / 27, (n / 9) % 3, (n / 3) % 3, n % 3))
}

impl<M: InvariantEnergy> HyperelasticMaterial for M {
    fn energy(&self, f: &Mat3) -> f64 {
        let [i1, i2, j] = invariants(f, |_| ([false; 3], ())).0.values;
        self.invariant_energy(i1, i2, j).0
    }

    fn first_piola(&self, f: &Mat3) -> Mat3 {
        self.evaluate(f, false).1
    }

    fn tangent(&self, f: &Mat3) -> Tangent {
        self.evaluate(f, true).2
    }

    /// `P = sum_a W_a dI_a/dF` and `A = sum_a W_a d2I_a/dF2 + sum_ab W_ab dI_a/dF dI_b/dF`
    /// from one evaluation of the invariants. The terms of an invariant the law does not use
    /// (zero W_a and W_ab, as I2 for neo-Hooke) are exact zeros and skipped.
    fn evaluate(&self, f: &Mat3, with_tangent: bool) -> (f64, Mat3, Tangent) {
        let (inv, (energy, w, h, used)) = invariants(f, |[i1, i2, j]| {
            let (energy, w, h) = self.invariant_energy(i1, i2, j);
            let used: [bool; 3] =
                std::array::from_fn(|a| w[a] != 0.0 || h[a].iter().any(|x| *x != 0.0));
            (used.map(|u| u && with_tangent), (energy, w, h, used))
        });
        let mut p = [[0.0; 3]; 3];
        for (a, g) in inv.gradients.iter().enumerate() {
            for i in 0..3 {
                for m in 0..3 {
                    p[i][m] += w[a] * g[i][m];
                }
            }
        }
        let mut t = [[0.0; 9]; 9];
        if with_tangent {
            let used: Vec<usize> = (0..3).filter(|&a| used[a]).collect();
            let flat = |m: &Mat3| -> [f64; 9] { std::array::from_fn(|r| m[r / 3][r % 3]) };
            let g: [[f64; 9]; 3] = std::array::from_fn(|a| flat(&inv.gradients[a]));
            for r in 0..9 {
                for s in 0..9 {
                    let mut v = 0.0;
                    for &a in &used {
                        v += w[a] * inv.hessians[a][r][s];
                        for &b in &used {
                            v += h[a][b] * g[a][r] * g[b][s];
                        }
                    }
                    t[r][s] = v;
                }
            }
        }
        (energy, p, t)
    }
}

/// The compressible neo-Hookean material in FEBio's form,
/// `W = mu/2 (I1 - 3) - mu ln J + lambda/2 (ln J)^2`.
///
/// At small strain it is Hooke's law with Lame constants lambda and mu.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeoHookean {
    /// Shear modulus mu, Pa.
    pub mu_pa: f64,
    /// Lame's first parameter lambda, Pa.
    pub lambda_pa: f64,
}

impl MaterialLaw for NeoHookean {
    fn volume_measure(&self) -> VolumeMeasure {
        VolumeMeasure::LnJ
    }

    fn with_small_strain(&self, m: &Material) -> std::sync::Arc<dyn HyperelasticMaterial> {
        std::sync::Arc::new(NeoHookean::from_linear(m))
    }

    fn name(&self) -> &'static str {
        "neo_hookean"
    }

    fn constants(&self) -> Vec<(String, f64)> {
        vec![("mu".into(), self.mu_pa), ("lambda".into(), self.lambda_pa)]
    }

    fn small_strain(&self) -> Material {
        Material::from_shear_bulk(self.mu_pa, self.lambda_pa + 2.0 * self.mu_pa / 3.0)
    }

    /// Refuse constants outside the material's range: mu > 0 and a positive bulk modulus
    /// lambda + 2 mu / 3.
    fn check(&self) -> Result<(), FemError> {
        let (mu, lambda) = (self.mu_pa, self.lambda_pa);
        if mu > 0.0 && mu.is_finite() && lambda.is_finite() && lambda + 2.0 * mu / 3.0 > 0.0 {
            Ok(())
        } else {
            Err(FemError::Material(format!(
                "neo-Hookean: mu = {mu} Pa, lambda = {lambda} Pa: need mu > 0 and lambda + 2 mu / 3 > 0"
            )))
        }
    }
}

impl NeoHookean {
    /// The neo-Hookean material that linearises to `m`.
    pub fn from_linear(m: &Material) -> NeoHookean {
        NeoHookean {
            mu_pa: m.mu(),
            lambda_pa: m.lambda(),
        }
    }
}

impl InvariantEnergy for NeoHookean {
    fn invariant_energy(&self, i1: f64, _i2: f64, j: f64) -> (f64, [f64; 3], [[f64; 3]; 3]) {
        let (mu, lambda) = (self.mu_pa, self.lambda_pa);
        let ln_j = j.ln();
        let w = 0.5 * mu * (i1 - 3.0) - mu * ln_j + 0.5 * lambda * ln_j * ln_j;
        let w_j = (-mu + lambda * ln_j) / j;
        let w_jj = (mu + lambda - lambda * ln_j) / (j * j);
        (
            w,
            [0.5 * mu, 0.0, w_j],
            [[0.0; 3], [0.0; 3], [0.0, 0.0, w_jj]],
        )
    }
}

/// The Mooney-Rivlin material in the isochoric/volumetric split of Abaqus and CalculiX,
/// `W = c10 (J^-2/3 I1 - 3) + c01 (J^-4/3 I2 - 3) + kappa/2 (J - 1)^2`; with c01 = 0 it is
/// their neo-Hooke material.
///
/// At small strain it is Hooke's law with shear modulus 2 (c10 + c01) and bulk modulus kappa.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MooneyRivlin {
    /// c10, Pa.
    pub c10_pa: f64,
    /// c01, Pa.
    pub c01_pa: f64,
    /// Bulk modulus kappa, Pa.
    pub kappa_pa: f64,
}

impl MaterialLaw for MooneyRivlin {
    fn with_small_strain(&self, m: &Material) -> std::sync::Arc<dyn HyperelasticMaterial> {
        let share = self.c01_pa / (self.c10_pa + self.c01_pa);
        std::sync::Arc::new(MooneyRivlin::from_linear(m, share))
    }

    fn name(&self) -> &'static str {
        "mooney_rivlin"
    }

    fn constants(&self) -> Vec<(String, f64)> {
        vec![
            ("c10".into(), self.c10_pa),
            ("c01".into(), self.c01_pa),
            ("kappa".into(), self.kappa_pa),
        ]
    }

    fn small_strain(&self) -> Material {
        Material::from_shear_bulk(2.0 * (self.c10_pa + self.c01_pa), self.kappa_pa)
    }

    /// Refuse constants outside the material's range: a positive initial shear modulus
    /// 2 (c10 + c01) and kappa > 0.
    fn check(&self) -> Result<(), FemError> {
        let (c10, c01, kappa) = (self.c10_pa, self.c01_pa, self.kappa_pa);
        if c10.is_finite() && c01.is_finite() && c10 + c01 > 0.0 && kappa > 0.0 && kappa.is_finite()
        {
            Ok(())
        } else {
            Err(FemError::Material(format!(
                "Mooney-Rivlin: c10 = {c10} Pa, c01 = {c01} Pa, kappa = {kappa} Pa: need c10 + c01 > 0 and kappa > 0"
            )))
        }
    }
}

impl MooneyRivlin {
    /// The Mooney-Rivlin material that linearises to `m`, with the share `c01_share` in
    /// [0, 1) of its shear modulus carried by c01 (0: the split neo-Hooke).
    pub fn from_linear(m: &Material, c01_share: f64) -> MooneyRivlin {
        let half_mu = 0.5 * m.mu();
        MooneyRivlin {
            c10_pa: half_mu * (1.0 - c01_share),
            c01_pa: half_mu * c01_share,
            kappa_pa: bulk_modulus(m),
        }
    }
}

impl InvariantEnergy for MooneyRivlin {
    fn invariant_energy(&self, i1: f64, i2: f64, j: f64) -> (f64, [f64; 3], [[f64; 3]; 3]) {
        let (c10, c01, kappa) = (self.c10_pa, self.c01_pa, self.kappa_pa);
        // J^-2/3 and J^-4/3 with their derivatives in J.
        let a = j.powf(-2.0 / 3.0);
        let (a_j, a_jj) = (-2.0 / 3.0 * a / j, 10.0 / 9.0 * a / (j * j));
        let b = a * a;
        let (b_j, b_jj) = (-4.0 / 3.0 * b / j, 28.0 / 9.0 * b / (j * j));
        let w = c10 * (a * i1 - 3.0) + c01 * (b * i2 - 3.0) + 0.5 * kappa * (j - 1.0).powi(2);
        let grad = [
            c10 * a,
            c01 * b,
            c10 * a_j * i1 + c01 * b_j * i2 + kappa * (j - 1.0),
        ];
        let hess = [
            [0.0, 0.0, c10 * a_j],
            [0.0, 0.0, c01 * b_j],
            [
                c10 * a_j,
                c01 * b_j,
                c10 * a_jj * i1 + c01 * b_jj * i2 + kappa,
            ],
        ];
        (w, grad, hess)
    }
}

/// The Ogden material in the isochoric/volumetric split of Abaqus,
/// `W = sum_p 2 mu_p / alpha_p^2 (l1^alpha_p + l2^alpha_p + l3^alpha_p - 3) + kappa/2 (J - 1)^2`,
/// with the isochoric principal stretches l_a = J^-1/3 lambda_a; one to three terms.
///
/// At small strain it is Hooke's law with shear modulus sum_p mu_p and bulk modulus kappa.
/// With the terms (mu 2 c10, alpha 2) and (mu 2 c01, alpha -2) it is [`MooneyRivlin`].
///
/// The energy is written through T_p = tr C^(alpha_p / 2) = sum_a lambda_a^alpha_p, as
/// `W = sum_p k_p (J^(-alpha_p / 3) T_p - 3) + kappa/2 (J - 1)^2`, k_p = 2 mu_p / alpha_p^2.
/// dT/dC is the matrix function f'(C) of f(x) = x^(alpha/2); its derivative follows from the
/// Daleckii-Krein formula, d f'(C)[H] = Q (G o Q^T H Q) Q^T in C's eigenbasis Q, with G the
/// divided differences of f' between eigenvalues (f'' where they coincide, as at F = I).
#[derive(Debug, Clone, PartialEq)]
pub struct Ogden {
    /// (mu_p in Pa, alpha_p) for each term.
    pub terms: Vec<(f64, f64)>,
    /// Bulk modulus kappa, Pa.
    pub kappa_pa: f64,
}

impl MaterialLaw for Ogden {
    fn with_small_strain(&self, m: &Material) -> std::sync::Arc<dyn HyperelasticMaterial> {
        let scale = m.mu() / self.terms.iter().map(|t| t.0).sum::<f64>();
        std::sync::Arc::new(Ogden {
            terms: self.terms.iter().map(|&(mu, a)| (scale * mu, a)).collect(),
            kappa_pa: bulk_modulus(m),
        })
    }

    fn name(&self) -> &'static str {
        "ogden"
    }

    fn constants(&self) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        for (p, (mu, alpha)) in self.terms.iter().enumerate() {
            out.push((format!("mu_{}", p + 1), *mu));
            out.push((format!("alpha_{}", p + 1), *alpha));
        }
        out.push(("kappa".into(), self.kappa_pa));
        out
    }

    fn small_strain(&self) -> Material {
        Material::from_shear_bulk(self.terms.iter().map(|t| t.0).sum(), self.kappa_pa)
    }

    /// Refuse constants outside the material's range: one to three terms, alpha_p non-zero,
    /// a positive initial shear modulus sum_p mu_p, kappa > 0.
    fn check(&self) -> Result<(), FemError> {
        let bad = |why: String| Err(FemError::Material(format!("Ogden: {why}")));
        if self.terms.is_empty() || self.terms.len() > 3 {
            return bad(format!(
                "{} terms given, 1 to 3 are supported",
                self.terms.len()
            ));
        }
        if let Some((p, _)) = self
            .terms
            .iter()
            .enumerate()
            .find(|(_, (m, a))| !(m.is_finite() && a.is_finite() && *a != 0.0))
        {
            return bad(format!(
                "term {}: alpha must be non-zero and both finite",
                p + 1
            ));
        }
        let mu0: f64 = self.terms.iter().map(|t| t.0).sum();
        if !(mu0 > 0.0) {
            return bad(format!(
                "the initial shear modulus sum of mu_p = {mu0} Pa must be positive"
            ));
        }
        if !(self.kappa_pa > 0.0 && self.kappa_pa.is_finite()) {
            return bad(format!("kappa = {} Pa must be positive", self.kappa_pa));
        }
        Ok(())
    }
}

impl Ogden {
    /// W, and per term p (dW/dT_p, d2W/dT_p dJ), then dW/dJ and d2W/dJ2, at T and J.
    fn partials(&self, t: &[f64], j: f64) -> (f64, Vec<(f64, f64)>, f64, f64) {
        let kappa = self.kappa_pa;
        let (mut w, mut w_j, mut w_jj) =
            (0.5 * kappa * (j - 1.0).powi(2), kappa * (j - 1.0), kappa);
        let per_term = self
            .terms
            .iter()
            .zip(t)
            .map(|(&(mu, alpha), &tp)| {
                let k = 2.0 * mu / (alpha * alpha);
                let e = -alpha / 3.0;
                let je = j.powf(e);
                w += k * (je * tp - 3.0);
                w_j += k * e * je / j * tp;
                w_jj += k * e * (e - 1.0) * je / (j * j) * tp;
                (k * je, k * e * je / j)
            })
            .collect();
        (w, per_term, w_j, w_jj)
    }

    /// W, P and (if asked) A at F.
    fn evaluate_all(&self, f: &Mat3, with_tangent: bool) -> (f64, Mat3, Tangent) {
        let (eig, q) = symmetric_eigen(&mul_tn(f, f));
        let (inv, ()) = invariants(f, |_| ([false, false, with_tangent], ()));
        let (j, dj, d2j) = (inv.values[2], inv.gradients[2], inv.hessians[2]);
        let terms: Vec<(f64, Mat3, Tangent)> = self
            .terms
            .iter()
            .map(|&(_, alpha)| trace_power(f, &eig, &q, 0.5 * alpha, with_tangent))
            .collect();
        let t: Vec<f64> = terms.iter().map(|x| x.0).collect();
        let (w, per_term, w_j, w_jj) = self.partials(&t, j);
        let mut p = [[0.0; 3]; 3];
        let mut a = [[0.0; 9]; 9];
        for r in 0..9 {
            let (i, jj) = (r / 3, r % 3);
            p[i][jj] = w_j * dj[i][jj]
                + per_term
                    .iter()
                    .zip(&terms)
                    .map(|(pt, tm)| pt.0 * tm.1[i][jj])
                    .sum::<f64>();
            if !with_tangent {
                continue;
            }
            for s in 0..9 {
                let (k, l) = (s / 3, s % 3);
                let mut v = w_j * d2j[r][s] + w_jj * dj[i][jj] * dj[k][l];
                for (pt, tm) in per_term.iter().zip(&terms) {
                    v += pt.0 * tm.2[r][s]
                        + pt.1 * (tm.1[i][jj] * dj[k][l] + dj[i][jj] * tm.1[k][l]);
                }
                a[r][s] = v;
            }
        }
        (w, p, a)
    }
}

impl HyperelasticMaterial for Ogden {
    fn energy(&self, f: &Mat3) -> f64 {
        let (eig, _) = symmetric_eigen(&mul_tn(f, f));
        let t: Vec<f64> = self
            .terms
            .iter()
            .map(|&(_, alpha)| eig.iter().map(|c| c.powf(0.5 * alpha)).sum())
            .collect();
        self.partials(&t, det3(f)).0
    }
    fn first_piola(&self, f: &Mat3) -> Mat3 {
        self.evaluate_all(f, false).1
    }
    fn tangent(&self, f: &Mat3) -> Tangent {
        self.evaluate_all(f, true).2
    }
    fn evaluate(&self, f: &Mat3, with_tangent: bool) -> (f64, Mat3, Tangent) {
        self.evaluate_all(f, with_tangent)
    }
}

/// x^beta and its derivatives 1 to 4 at x.
fn power_derivatives(x: f64, beta: f64) -> [f64; 5] {
    let mut out = [x.powf(beta); 5];
    let mut coefficient = 1.0;
    for (n, v) in out.iter_mut().enumerate().skip(1) {
        coefficient *= beta - (n - 1) as f64;
        *v = coefficient * x.powf(beta - n as f64);
    }
    out
}

/// One Ogden term's T = tr C^beta, dT/dF and (if asked) d2T/dF2, from C's eigenvalues `c` and
/// eigenvectors (the columns of `q`).
fn trace_power(
    f: &Mat3,
    c: &[f64; 3],
    q: &Mat3,
    beta: f64,
    with_hessian: bool,
) -> (f64, Mat3, Tangent) {
    let d: [[f64; 5]; 3] = std::array::from_fn(|a| power_derivatives(c[a], beta));
    let t = d.iter().map(|da| da[0]).sum();
    // G = f'(C) = Q diag(f'(c_a)) Q^T; dT/dF = 2 F G.
    let g: Mat3 = std::array::from_fn(|m| {
        std::array::from_fn(|n| (0..3).map(|a| q[m][a] * d[a][1] * q[n][a]).sum())
    });
    let fg = mul(f, &g);
    let grad: Mat3 = std::array::from_fn(|i| std::array::from_fn(|jj| 2.0 * fg[i][jj]));
    let mut hess = [[0.0; 9]; 9];
    if !with_hessian {
        return (t, grad, hess);
    }
    // Divided differences of f' between eigenvalues. Within a relative gap of 1e-3, the
    // symmetric Taylor series about the midpoint m, f''(m) + f''''(m) h^2 / 24 (error ~ h^4),
    // where the quotient would lose digits.
    let gamma: Mat3 = std::array::from_fn(|a| {
        std::array::from_fn(|b| {
            let h = c[a] - c[b];
            if h.abs() > 1e-3 * c[a].max(c[b]) {
                (d[a][1] - d[b][1]) / h
            } else {
                let m = power_derivatives(0.5 * (c[a] + c[b]), beta);
                m[2] + m[4] * h * h / 24.0
            }
        })
    });
    for k in 0..3 {
        for l in 0..3 {
            // dC for a unit change of F_kL: dC_MN = d_ML F_kN + F_kM d_NL.
            let dc: Mat3 = std::array::from_fn(|m| {
                std::array::from_fn(|n| {
                    (if m == l { f[k][n] } else { 0.0 }) + if n == l { f[k][m] } else { 0.0 }
                })
            });
            let hq = mul(&mul_tn(q, &dc), q);
            let inner: Mat3 =
                std::array::from_fn(|a| std::array::from_fn(|b| gamma[a][b] * hq[a][b]));
            let fdg = mul(f, &mul_nt(&mul(q, &inner), q));
            for i in 0..3 {
                for jj in 0..3 {
                    let delta = if i == k { g[l][jj] } else { 0.0 };
                    hess[3 * i + jj][3 * k + l] = 2.0 * (delta + fdg[i][jj]);
                }
            }
        }
    }
    (t, grad, hess)
}

/// The eigenvalues and orthonormal eigenvectors (columns) of the symmetric matrix `a`, by
/// cyclic Jacobi rotations (accurate to rounding, repeated eigenvalues included).
fn symmetric_eigen(a: &Mat3) -> ([f64; 3], Mat3) {
    let mut a = *a;
    let mut q = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let scale = a
        .iter()
        .flatten()
        .fold(f64::MIN_POSITIVE, |m, v| m.max(v.abs()));
    for _sweep in 0..50 {
        let off = (a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2)).sqrt();
        if off <= 1e-17 * scale {
            break;
        }
        for (p, r) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][r] == 0.0 {
                continue;
            }
            // The rotation in the (p, r) plane that zeroes a[p][r] (Golub and Van Loan 8.5.2).
            let theta = (a[r][r] - a[p][p]) / (2.0 * a[p][r]);
            let t = if theta == 0.0 {
                1.0
            } else {
                theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (x, y) = (row[p], row[r]);
                row[p] = c * x - s * y;
                row[r] = s * x + c * y;
            }
            for k in 0..3 {
                let (x, y) = (a[p][k], a[r][k]);
                a[p][k] = c * x - s * y;
                a[r][k] = s * x + c * y;
            }
            for row in q.iter_mut() {
                let (x, y) = (row[p], row[r]);
                row[p] = c * x - s * y;
                row[r] = s * x + c * y;
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2]], q)
}

fn transpose(m: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| m[j][i]))
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// a^T b.
fn mul_tn(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[k][i] * b[k][j]).sum()))
}

/// a b^T.
fn mul_nt(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[j][k]).sum()))
}

#[cfg(test)]
mod tests {
    use super::*;

    const E_PA: f64 = 50e3;

    fn linear(nu: f64) -> Material {
        Material {
            youngs_modulus_pa: E_PA,
            poisson_ratio: nu,
        }
    }

    /// The materials under test, each linearising to E = 50 kPa and the given nu.
    fn materials(nu: f64) -> Vec<(&'static str, Box<dyn HyperelasticMaterial>)> {
        let m = linear(nu);
        vec![
            ("neo-Hookean (ln J)", Box::new(NeoHookean::from_linear(&m))),
            (
                "split neo-Hooke",
                Box::new(MooneyRivlin::from_linear(&m, 0.0)),
            ),
            (
                "Mooney-Rivlin",
                Box::new(MooneyRivlin::from_linear(&m, 0.3)),
            ),
            ("Ogden, 3 terms", Box::new(ogden_from_linear(&m))),
        ]
    }

    /// A three-term Ogden material (alphas 1.3, 5 and -2, the exponents of Ogden's 1972 fit
    /// to Treloar's rubber) scaled to the shear modulus of `m`, with its bulk modulus.
    fn ogden_from_linear(m: &Material) -> Ogden {
        let shares = [(1.491, 1.3), (0.003, 5.0), (-0.023, -2.0)];
        let total: f64 = shares.iter().map(|s| s.0).sum();
        Ogden {
            terms: shares
                .iter()
                .map(|&(mu, a)| (m.mu() * mu / total, a))
                .collect(),
            kappa_pa: bulk_modulus(m),
        }
    }

    /// Ogden with the terms (2 c10, 2) and (2 c01, -2) is Mooney-Rivlin: the spectral code
    /// against the invariant code, at random deformations and at F = I and a stretch with
    /// two equal eigenvalues (the divided differences' limits).
    #[test]
    fn ogden_with_alphas_2_and_minus_2_is_mooney_rivlin() {
        let mr = MooneyRivlin::from_linear(&linear(0.45), 0.3);
        let og = Ogden {
            terms: vec![(2.0 * mr.c10_pa, 2.0), (2.0 * mr.c01_pa, -2.0)],
            kappa_pa: mr.kappa_pa,
        };
        og.check().unwrap();
        let mut fs = random_deformations(10);
        fs.push([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        fs.push([[1.2, 0.0, 0.0], [0.0, 1.2, 0.0], [0.0, 0.0, 0.9]]);
        let mut worst = 0.0f64;
        for f in fs {
            let (a, b) = (mr.tangent(&f), og.tangent(&f));
            let scale = max_abs(a.iter().flatten().copied());
            for r in 0..9 {
                for s in 0..9 {
                    worst = worst.max((a[r][s] - b[r][s]).abs() / scale);
                }
            }
            let (p, q) = (mr.first_piola(&f), og.first_piola(&f));
            for i in 0..3 {
                for k in 0..3 {
                    worst = worst.max((p[i][k] - q[i][k]).abs() / mr.c10_pa);
                }
            }
            let (wa, wb) = (mr.energy(&f), og.energy(&f));
            assert!((wa - wb).abs() <= 1e-12 * mr.c10_pa, "{wa} vs {wb}");
        }
        println!("Ogden (2, -2) vs Mooney-Rivlin: largest difference {worst:.1e}");
        assert!(worst < 1e-10, "{worst}");
    }

    #[test]
    fn neo_hookean_and_mooney_rivlin_constants_out_of_range_are_refused() {
        assert!(NeoHookean::from_linear(&linear(0.49)).check().is_ok());
        let nh = |mu_pa, lambda_pa| NeoHookean { mu_pa, lambda_pa }.check();
        assert!(nh(0.0, 1e4).unwrap_err().to_string().contains("mu = 0 Pa"));
        assert!(nh(1e4, -7e3).is_err(), "negative bulk modulus");
        assert!(
            nh(1e4, -6e3).is_ok(),
            "negative lambda, positive bulk modulus"
        );
        assert!(
            MooneyRivlin::from_linear(&linear(0.45), 0.3)
                .check()
                .is_ok()
        );
        let mr = |c10_pa, c01_pa, kappa_pa| {
            MooneyRivlin {
                c10_pa,
                c01_pa,
                kappa_pa,
            }
            .check()
        };
        assert!(mr(-1e3, 1e3, 1e5).is_err());
        assert!(mr(2e3, -1e3, 1e5).is_ok());
        assert!(
            mr(1e3, 0.0, 0.0)
                .unwrap_err()
                .to_string()
                .contains("kappa = 0 Pa")
        );
        assert!(mr(f64::NAN, 0.0, 1e5).is_err());
    }

    #[test]
    fn ogden_constants_out_of_range_are_refused() {
        let check = |terms: Vec<(f64, f64)>, kappa_pa: f64| Ogden { terms, kappa_pa }.check();
        assert!(check(vec![(1e3, 2.0)], 1e5).is_ok());
        for (terms, kappa, needle) in [
            (vec![], 1e5, "0 terms"),
            (vec![(1e3, 2.0); 4], 1e5, "4 terms"),
            (vec![(1e3, 0.0)], 1e5, "term 1: alpha"),
            (vec![(-1e3, 2.0)], 1e5, "initial shear modulus"),
            (vec![(1e3, 2.0)], 0.0, "kappa"),
        ] {
            let err = check(terms, kappa).unwrap_err().to_string();
            assert!(err.contains(needle), "{err}");
        }
    }

    /// Finite deformations I + 0.35 R (R uniform in [-1, 1]), from a fixed generator.
    fn random_deformations(count: usize) -> Vec<Mat3> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut out = Vec::new();
        while out.len() < count {
            let f: Mat3 = std::array::from_fn(|i| {
                std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 } + 0.35 * next())
            });
            if det3(&f) > 0.3 {
                out.push(f);
            }
        }
        out
    }

    fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
        v.fold(0.0, |m, x| m.max(x.abs()))
    }

    /// P against central differences of W, and A against central differences of P, at 20
    /// random finite deformations (stretches up to about 1.6, nu = 0.45 and 0.49).
    #[test]
    fn stress_and_tangent_are_the_derivatives_of_the_energy() {
        let h = 1e-6;
        for nu in [0.45, 0.49] {
            for (name, m) in materials(nu) {
                let (mut worst_p, mut worst_a) = (0.0f64, 0.0f64);
                for f in random_deformations(20) {
                    let p = m.first_piola(&f);
                    let a = m.tangent(&f);
                    let scale_p = max_abs(p.iter().flatten().copied());
                    let scale_a = max_abs(a.iter().flatten().copied());
                    for r in 0..9 {
                        let (i, jj) = (r / 3, r % 3);
                        let (mut fp, mut fm) = (f, f);
                        fp[i][jj] += h;
                        fm[i][jj] -= h;
                        let dw = (m.energy(&fp) - m.energy(&fm)) / (2.0 * h);
                        worst_p = worst_p.max((dw - p[i][jj]).abs() / scale_p);
                        let (pp, pm) = (m.first_piola(&fp), m.first_piola(&fm));
                        for s in 0..9 {
                            let dp = (pp[s / 3][s % 3] - pm[s / 3][s % 3]) / (2.0 * h);
                            worst_a = worst_a.max((dp - a[s][r]).abs() / scale_a);
                        }
                    }
                }
                println!(
                    "{name}, nu {nu}: |P - dW/dF| {worst_p:.1e}, |A - dP/dF| {worst_a:.1e} of the largest entry"
                );
                // Measured: at most 2.2e-9 (Ogden's P; the others 6.4e-10), the rounding of
                // the differences; held to 3x.
                assert!(
                    worst_p < 7e-9 && worst_a < 7e-9,
                    "{name}: {worst_p} {worst_a}"
                );
            }
        }
    }

    /// The tangent's major symmetry A_iJkL = A_kLiJ (it is a second derivative of W).
    #[test]
    fn the_tangent_has_major_symmetry() {
        for (name, m) in materials(0.45) {
            for f in random_deformations(5) {
                let a = m.tangent(&f);
                let scale = max_abs(a.iter().flatten().copied());
                for r in 0..9 {
                    for s in 0..9 {
                        assert!((a[r][s] - a[s][r]).abs() < 1e-12 * scale, "{name}");
                    }
                }
            }
        }
    }

    /// The one-call evaluation elements use returns the separate methods' W, P and A (P and A
    /// are computed by the same code, so to the bit; Ogden's W by another path, to rounding),
    /// and zeros for A when no tangent is asked for.
    #[test]
    fn evaluate_returns_the_energy_stress_and_tangent() {
        for (name, m) in materials(0.45) {
            for f in random_deformations(5) {
                let (w, p, a) = m.evaluate(&f, true);
                let (w0, p0, a0) = m.evaluate(&f, false);
                assert!((w - m.energy(&f)).abs() <= 1e-13 * w.abs(), "{name}: {w}");
                assert_eq!(w, w0, "{name}");
                assert_eq!(p, m.first_piola(&f), "{name}");
                assert_eq!(p0, p, "{name}");
                assert_eq!(a, m.tangent(&f), "{name}");
                assert!(a0.iter().flatten().all(|x| *x == 0.0), "{name}");
            }
        }
    }

    /// A rotation by `angle` about the unit vector `axis` (Rodrigues' formula).
    fn rotation(axis: [f64; 3], angle: f64) -> Mat3 {
        let (s, c) = angle.sin_cos();
        let [x, y, z] = axis;
        [
            [
                c + x * x * (1.0 - c),
                x * y * (1.0 - c) - z * s,
                x * z * (1.0 - c) + y * s,
            ],
            [
                y * x * (1.0 - c) + z * s,
                c + y * y * (1.0 - c),
                y * z * (1.0 - c) - x * s,
            ],
            [
                z * x * (1.0 - c) - y * s,
                z * y * (1.0 - c) + x * s,
                c + z * z * (1.0 - c),
            ],
        ]
    }

    /// A superposed rigid rotation Q leaves W unchanged and rotates the Cauchy stress:
    /// W(Q F) = W(F), sigma(Q F) = Q sigma(F) Q^T.
    #[test]
    fn a_superposed_rotation_changes_neither_energy_nor_stress() {
        let n = 1.0 / 14f64.sqrt();
        let q = rotation([n, 2.0 * n, 3.0 * n], 0.9);
        for (name, m) in materials(0.45) {
            for f in random_deformations(10) {
                let qf = mul(&q, &f);
                let (w, wq) = (m.energy(&f), m.energy(&qf));
                assert!(
                    (w - wq).abs() <= 1e-12 * w.abs().max(E_PA),
                    "{name}: {w} vs {wq}"
                );
                let s = m.cauchy(&f);
                let rotated = mul_nt(&mul(&q, &s), &q);
                let sq = m.cauchy(&qf);
                let scale = max_abs(s.iter().flatten().copied());
                for i in 0..3 {
                    for k in 0..3 {
                        assert!((sq[i][k] - rotated[i][k]).abs() < 1e-11 * scale, "{name}");
                    }
                }
            }
        }
    }

    /// At a strain of 1e-6 each material is Hooke's law of the same E and nu,
    /// sigma = lambda tr(eps) I + 2 mu eps, to 8e-6 of the stress (measured 2.6e-6: the error is of the order of
    /// the strain).
    #[test]
    fn at_small_strain_each_material_is_the_linear_material() {
        let eps = 1e-6;
        let mut worst = 0.0f64;
        for nu in [0.3, 0.45, 0.49] {
            let lin = linear(nu);
            for (name, m) in materials(nu) {
                for g in random_deformations(5) {
                    let h: Mat3 = std::array::from_fn(|i| {
                        std::array::from_fn(|j| g[i][j] - if i == j { 1.0 } else { 0.0 })
                    });
                    let f: Mat3 = std::array::from_fn(|i| {
                        std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 } + eps * h[i][j])
                    });
                    let e: Mat3 = std::array::from_fn(|i| {
                        std::array::from_fn(|j| 0.5 * eps * (h[i][j] + h[j][i]))
                    });
                    let tr = e[0][0] + e[1][1] + e[2][2];
                    let p = m.first_piola(&f);
                    let hooke: Mat3 = std::array::from_fn(|i| {
                        std::array::from_fn(|j| {
                            lin.lambda() * tr * if i == j { 1.0 } else { 0.0 }
                                + 2.0 * lin.mu() * e[i][j]
                        })
                    });
                    let scale = max_abs(hooke.iter().flatten().copied());
                    for i in 0..3 {
                        for j in 0..3 {
                            worst = worst.max((p[i][j] - hooke[i][j]).abs() / scale);
                            assert!(
                                (p[i][j] - hooke[i][j]).abs() < 8e-6 * scale,
                                "{name}, nu {nu}: {} vs {}",
                                p[i][j],
                                hooke[i][j]
                            );
                        }
                    }
                }
            }
        }
        println!("small strain: largest |P - Hooke| {worst:.1e} of the stress");
    }

    /// Closed forms worked by hand from each energy (not from the code's invariants).
    ///
    /// Dilation F = s I: the neo-Hookean's P = [mu (s - 1/s) + 3 lambda ln(s) / s] I; the
    /// split forms' isochoric part vanishes, P = kappa (s^3 - 1) s^2 I.
    ///
    /// Simple shear F = I + gamma e1 e2 (J = 1): for the neo-Hookean, sigma = mu (B - I), so
    /// sigma_12 = mu gamma, sigma_11 = mu gamma^2, sigma_22 = sigma_33 = 0. For Mooney-Rivlin
    /// the pressure-free parts (Ogden, Non-linear Elastic Deformations, 1984, section 5.2.2):
    /// sigma_12 = 2 (c10 + c01) gamma, sigma_11 - sigma_22 = 2 (c10 + c01) gamma^2,
    /// sigma_22 - sigma_33 = -2 c01 gamma^2.
    #[test]
    fn dilation_and_simple_shear_match_their_closed_forms() {
        let lin = linear(0.45);
        let nh = NeoHookean::from_linear(&lin);
        let mr = MooneyRivlin::from_linear(&lin, 0.3);
        let close = |a: f64, b: f64, scale: f64| (a - b).abs() < 1e-12 * scale;
        for s in [0.8, 1.1, 1.3] {
            let f = [[s, 0.0, 0.0], [0.0, s, 0.0], [0.0, 0.0, s]];
            let p_nh = nh.mu_pa * (s - 1.0 / s) + 3.0 * nh.lambda_pa * s.ln() / s;
            let p_mr = mr.kappa_pa * (s.powi(3) - 1.0) * s * s;
            for (p, expected) in [(nh.first_piola(&f), p_nh), (mr.first_piola(&f), p_mr)] {
                for i in 0..3 {
                    for j in 0..3 {
                        let e = if i == j { expected } else { 0.0 };
                        assert!(
                            close(p[i][j], e, expected.abs()),
                            "s {s}: {} vs {e}",
                            p[i][j]
                        );
                    }
                }
            }
        }
        for gamma in [0.2, 0.5, 1.0] {
            let f = [[1.0, gamma, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            let s = nh.cauchy(&f);
            let mu = nh.mu_pa;
            for (got, expected) in [
                (s[0][1], mu * gamma),
                (s[0][0], mu * gamma * gamma),
                (s[1][1], 0.0),
                (s[2][2], 0.0),
            ] {
                assert!(
                    close(got, expected, mu),
                    "gamma {gamma}: {got} vs {expected}"
                );
            }
            let s = mr.cauchy(&f);
            let (c10, c01) = (mr.c10_pa, mr.c01_pa);
            for (got, expected) in [
                (s[0][1], 2.0 * (c10 + c01) * gamma),
                (s[0][0] - s[1][1], 2.0 * (c10 + c01) * gamma * gamma),
                (s[1][1] - s[2][2], -2.0 * c01 * gamma * gamma),
            ] {
                assert!(
                    close(got, expected, c10),
                    "gamma {gamma}: {got} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn an_inverted_deformation_is_refused() {
        let f = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -0.1]];
        let err = check_deformation(&f).unwrap_err().to_string();
        assert!(err.contains("det F = -1.000e-1"), "{err}");
        assert!(check_deformation(&[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).is_ok());
    }
}
