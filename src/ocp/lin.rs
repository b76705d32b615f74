//! Small affine expressions c + Σ aⱼ·xⱼ over the OCP variables, stored inline (no heap),
//! so that every constraint and every reported quantity is written once as an
//! expression and used both to assemble the sparse matrices and to evaluate the
//! solution.

use std::ops::{Add, Mul, Neg, Sub};

/// Most terms any expression of the model needs (the wasted energy of a node has 13).
const CAP: usize = 16;

/// An affine expression in the scaled OCP variables.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lin {
    len: usize,
    idx: [u32; CAP],
    coef: [f64; CAP],
    /// Constant term.
    pub c: f64,
}

impl Lin {
    /// The constant `c`.
    pub fn cst(c: f64) -> Lin {
        Lin {
            len: 0,
            idx: [0; CAP],
            coef: [0.0; CAP],
            c,
        }
    }

    /// The variable x_j.
    pub fn var(j: usize) -> Lin {
        Lin::cst(0.0).plus(j, 1.0)
    }

    /// Adds a·x_j, merging with an existing term of x_j.
    pub fn plus(mut self, j: usize, a: f64) -> Lin {
        let j = j as u32;
        for t in 0..self.len {
            if self.idx[t] == j {
                self.coef[t] += a;
                return self;
            }
        }
        assert!(self.len < CAP, "affine expression exceeds {CAP} terms");
        self.idx[self.len] = j;
        self.coef[self.len] = a;
        self.len += 1;
        self
    }

    /// The terms (variable index, coefficient), zero coefficients skipped.
    pub fn terms(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.len)
            .map(|t| (self.idx[t] as usize, self.coef[t]))
            .filter(|(_, a)| *a != 0.0)
    }

    /// Value at x.
    pub fn eval(&self, x: &[f64]) -> f64 {
        self.terms().fold(self.c, |acc, (j, a)| acc + a * x[j])
    }
}

impl Add for Lin {
    type Output = Lin;
    fn add(self, o: Lin) -> Lin {
        let mut r = self;
        for t in 0..o.len {
            r = r.plus(o.idx[t] as usize, o.coef[t]);
        }
        r.c += o.c;
        r
    }
}

impl Add<f64> for Lin {
    type Output = Lin;
    fn add(mut self, c: f64) -> Lin {
        self.c += c;
        self
    }
}

impl Mul<f64> for Lin {
    type Output = Lin;
    fn mul(mut self, s: f64) -> Lin {
        for t in 0..self.len {
            self.coef[t] *= s;
        }
        self.c *= s;
        self
    }
}

impl Neg for Lin {
    type Output = Lin;
    fn neg(self) -> Lin {
        self * -1.0
    }
}

impl Sub for Lin {
    type Output = Lin;
    fn sub(self, o: Lin) -> Lin {
        self + (-o)
    }
}

impl Sub<f64> for Lin {
    type Output = Lin;
    fn sub(self, c: f64) -> Lin {
        self + (-c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merges_terms_and_evaluates() {
        let e = (Lin::var(0) * 2.0 + Lin::var(1) - Lin::var(0) + 3.0) * 2.0;
        let x = [5.0, 7.0];
        assert_eq!(e.terms().count(), 2);
        assert!((e.eval(&x) - 2.0 * (5.0 + 7.0 + 3.0)).abs() < 1e-12);
        let z = Lin::var(0) - Lin::var(0);
        assert_eq!(z.terms().count(), 0);
    }
}
