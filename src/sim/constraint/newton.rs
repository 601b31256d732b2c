//! MuJoCo's convex constraint problem over the accelerations, solved to its
//! optimum by Newton's method with an exact line search.
//!
//! With every row one-sided (the pyramidal cone's edges, joint limits) the
//! problem is
//!
//! ```text
//! minimise over a:  ½ (a − a₀)ᵀ M (a − a₀) + ½ Σᵢ Dᵢ min(0, Jᵢ a − arefᵢ)²
//! ```
//!
//! with `a₀` the unconstrained accelerations, `Dᵢ = 1/Rᵢ` a row's stiffness
//! (the inverse of its regulariser) and `arefᵢ` its reference acceleration.
//! The cost is convex and piecewise quadratic, so along a search direction
//! its slope is piecewise linear: the line search walks the rows'
//! breakpoints in order and lands on the exact minimum. Once a Newton step
//! keeps every row on the side it started on, it was the exact minimiser of
//! the quadratic that holds there, so the optimum: that is the stopping test,
//! and the result does not depend on where the search started (to rounding).
//! A row's force is `fᵢ = −Dᵢ min(0, Jᵢ a − arefᵢ) ≥ 0`.

use super::dense::{NotPositiveDefinite, cholesky_in_place, cholesky_solve, dot, mul_vec};

/// The most Newton iterations; each one is exact on the rows' current
/// sides, so a handful suffice (MuJoCo's default cap is 100).
const MAX_ITERATIONS: usize = 100;

/// The problem's data: `m` is `nv × nv` row-major, `j` is `rows × nv`.
pub struct Problem<'a> {
    pub nv: usize,
    pub m: &'a [f64],
    pub a0: &'a [f64],
    pub j: &'a [f64],
    pub aref: &'a [f64],
    pub d: &'a [f64],
}

impl Problem<'_> {
    fn rows(&self) -> usize {
        self.aref.len()
    }

    fn row(&self, i: usize) -> &[f64] {
        &self.j[i * self.nv..(i + 1) * self.nv]
    }
}

/// The solver's buffers, kept between steps so that a step allocates nothing
/// once they have grown to the largest problem seen.
#[derive(Default)]
pub struct Newton {
    hessian: Vec<f64>,
    gradient: Vec<f64>,
    direction: Vec<f64>,
    m_direction: Vec<f64>,
    residual: Vec<f64>,
    jar: Vec<f64>,
    j_direction: Vec<f64>,
    active: Vec<bool>,
    breakpoints: Vec<(f64, usize)>,
}

impl Newton {
    /// Solves `problem` starting from `qacc`, which holds the optimum on
    /// return; the iterations taken.
    pub fn solve(
        &mut self,
        problem: &Problem,
        qacc: &mut [f64],
    ) -> Result<usize, NotPositiveDefinite> {
        let (nv, rows) = (problem.nv, problem.rows());
        debug_assert_eq!(problem.j.len(), rows * nv);
        resize(&mut self.hessian, nv * nv);
        for v in [
            &mut self.gradient,
            &mut self.direction,
            &mut self.m_direction,
            &mut self.residual,
        ] {
            resize(v, nv);
        }
        resize(&mut self.jar, rows);
        resize(&mut self.j_direction, rows);
        self.active.clear();
        self.active.resize(rows, false);
        self.update_rows(problem, qacc);
        for iteration in 1..=MAX_ITERATIONS {
            self.newton_direction(problem, qacc)?;
            let step = self.exact_line_search(problem);
            for (a, p) in qacc.iter_mut().zip(&self.direction) {
                *a += step * p;
            }
            if !self.update_rows(problem, qacc) {
                return Ok(iteration);
            }
        }
        Ok(MAX_ITERATIONS)
    }

    /// `Jᵢ a − arefᵢ` and each row's side at `qacc`; whether a side changed.
    fn update_rows(&mut self, problem: &Problem, qacc: &[f64]) -> bool {
        let mut changed = false;
        for i in 0..problem.rows() {
            let jar = dot(problem.row(i), qacc) - problem.aref[i];
            self.jar[i] = jar;
            let active = jar < 0.0;
            changed |= active != self.active[i];
            self.active[i] = active;
        }
        changed
    }

    /// The Newton direction `−H⁻¹ g` on the rows' current sides.
    fn newton_direction(
        &mut self,
        problem: &Problem,
        qacc: &[f64],
    ) -> Result<(), NotPositiveDefinite> {
        let nv = problem.nv;
        for (r, (a, a0)) in self.residual.iter_mut().zip(qacc.iter().zip(problem.a0)) {
            *r = a - a0;
        }
        mul_vec(problem.m, nv, &self.residual, &mut self.gradient);
        self.hessian.copy_from_slice(problem.m);
        for i in (0..problem.rows()).filter(|&i| self.active[i]) {
            let (row, d) = (problem.row(i), problem.d[i]);
            let scaled = d * self.jar[i];
            for (g, x) in self.gradient.iter_mut().zip(row) {
                *g += scaled * x;
            }
            for r in 0..nv {
                if row[r] == 0.0 {
                    continue;
                }
                let dr = d * row[r];
                // The lower triangle is all the factorization reads.
                let lower = &mut self.hessian[r * nv..r * nv + r + 1];
                for (h, x) in lower.iter_mut().zip(row) {
                    *h += dr * x;
                }
            }
        }
        cholesky_in_place(&mut self.hessian, nv)?;
        for (p, g) in self.direction.iter_mut().zip(&self.gradient) {
            *p = -g;
        }
        cholesky_solve(&self.hessian, nv, &mut self.direction);
        Ok(())
    }

    /// The step along the direction that minimises the cost exactly: the
    /// root of its piecewise-linear slope `φ'(α) = c + s α`, found segment by
    /// segment between the rows' breakpoints.
    fn exact_line_search(&mut self, problem: &Problem) -> f64 {
        let p = &self.direction;
        mul_vec(problem.m, problem.nv, p, &mut self.m_direction);
        let mut slope = dot(p, &self.m_direction);
        if slope.is_nan() || slope <= 0.0 {
            // No direction: the start is the optimum.
            return 0.0;
        }
        // pᵀ M (a − a₀), with the residual newton_direction took at this a.
        let mut intercept = dot(&self.m_direction, &self.residual);
        self.breakpoints.clear();
        for i in 0..problem.rows() {
            let jp = dot(problem.row(i), p);
            self.j_direction[i] = jp;
            let jar = self.jar[i];
            // Active just after α = 0.
            if jar < 0.0 || (jar == 0.0 && jp < 0.0) {
                slope += problem.d[i] * jp * jp;
                intercept += problem.d[i] * jp * jar;
            }
            if jp != 0.0 {
                let at = -jar / jp;
                if at > 0.0 {
                    self.breakpoints.push((at, i));
                }
            }
        }
        self.breakpoints
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(at, i) in &self.breakpoints {
            let root = -intercept / slope;
            if root <= at {
                return root;
            }
            // Row i changes side at `at`: it starts pulling if it moves
            // further into violation, stops if it moves out.
            let (d, jp, jar) = (problem.d[i], self.j_direction[i], self.jar[i]);
            let sign = if jp < 0.0 { 1.0 } else { -1.0 };
            slope += sign * d * jp * jp;
            intercept += sign * d * jp * jar;
        }
        -intercept / slope
    }
}

fn resize(v: &mut Vec<f64>, n: usize) {
    v.clear();
    v.resize(n, 0.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// M, a₀, J, aref, D.
    type Data = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

    /// A fixed pseudo-random problem: `nv` DoFs, `rows` rows.
    fn problem_data(nv: usize, rows: usize, seed: u64) -> Data {
        let mut state = seed;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let b: Vec<f64> = (0..nv * nv).map(|_| next()).collect();
        let mut m = vec![0.0; nv * nv];
        for i in 0..nv {
            for j in 0..nv {
                m[i * nv + j] = (0..nv).map(|k| b[k * nv + i] * b[k * nv + j]).sum::<f64>()
                    + if i == j { 0.5 } else { 0.0 };
            }
        }
        let a0 = (0..nv).map(|_| 10.0 * next()).collect();
        let j = (0..rows * nv).map(|_| next()).collect();
        let aref = (0..rows).map(|_| 5.0 * next()).collect();
        let d = (0..rows).map(|_| 100.0 * (1.5 + next())).collect();
        (m, a0, j, aref, d)
    }

    /// The cost's gradient at `a` (zero at the optimum).
    fn gradient(p: &Problem, a: &[f64]) -> Vec<f64> {
        let r: Vec<f64> = a.iter().zip(p.a0).map(|(x, y)| x - y).collect();
        let mut g = vec![0.0; p.nv];
        mul_vec(p.m, p.nv, &r, &mut g);
        for i in 0..p.rows() {
            let jar = dot(p.row(i), a) - p.aref[i];
            if jar < 0.0 {
                for (gk, x) in g.iter_mut().zip(p.row(i)) {
                    *gk += p.d[i] * jar * x;
                }
            }
        }
        g
    }

    #[test]
    fn without_rows_the_accelerations_are_the_free_ones() {
        let (m, a0, _, _, _) = problem_data(5, 0, 1);
        let p = Problem {
            nv: 5,
            m: &m,
            a0: &a0,
            j: &[],
            aref: &[],
            d: &[],
        };
        let mut a = vec![3.0; 5];
        Newton::default().solve(&p, &mut a).unwrap();
        for (x, y) in a.iter().zip(&a0) {
            assert!((x - y).abs() < 1e-12, "{a:?} vs {a0:?}");
        }
    }

    #[test]
    fn one_row_on_one_dof_has_the_closed_form() {
        // min ½ m (a − a0)² + ½ D min(0, a − aref)²: a = (m a0 + D aref)/(m + D)
        // when a0 < aref.
        let (m, a0, aref, d) = (2.0, -3.0, 1.0, 50.0);
        let p = Problem {
            nv: 1,
            m: &[m],
            a0: &[a0],
            j: &[1.0],
            aref: &[aref],
            d: &[d],
        };
        let mut a = [0.0];
        Newton::default().solve(&p, &mut a).unwrap();
        let want = (m * a0 + d * aref) / (m + d);
        assert!((a[0] - want).abs() < 1e-12, "{} vs {want}", a[0]);
    }

    #[test]
    fn random_problems_reach_their_optimum_from_any_start() {
        let mut solver = Newton::default();
        for seed in 0..50 {
            let (nv, rows) = (14, 4 + (seed as usize % 40));
            let (m, a0, j, aref, d) = problem_data(nv, rows, seed);
            let p = Problem {
                nv,
                m: &m,
                a0: &a0,
                j: &j,
                aref: &aref,
                d: &d,
            };
            let mut from_free = a0.clone();
            let iterations = solver.solve(&p, &mut from_free).unwrap();
            assert!(
                iterations < MAX_ITERATIONS,
                "seed {seed}: {iterations} iterations"
            );
            let scale = d.iter().cloned().fold(1.0, f64::max) * 100.0;
            let g = gradient(&p, &from_free);
            assert!(
                g.iter().all(|x| x.abs() < 1e-9 * scale),
                "seed {seed}: {g:?}"
            );
            let mut from_zero = vec![0.0; nv];
            solver.solve(&p, &mut from_zero).unwrap();
            for (x, y) in from_free.iter().zip(&from_zero) {
                assert!((x - y).abs() < 1e-9 * (1.0 + y.abs()), "seed {seed}");
            }
        }
    }
}
