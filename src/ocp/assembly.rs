//! Generic sparse conic assembly for Clarabel, independent of the physics: rows are
//! collected one affine expression at a time (nonnegative rows, 3-dimensional
//! second-order cones), each tagged with the caller's label, and finished into the
//! column-compressed `A`, `b` and the cone list of the program
//! min qᵀx s.t. A·x + s = b, s ∈ K.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;

use super::lin::Lin;

/// A conic program for Clarabel: min qᵀx s.t. A·x + s = b, s ∈ K (rows: all
/// nonnegative rows first, then 3-dimensional second-order cones). `T` labels a row.
pub(crate) struct Program<T> {
    pub a: CscMatrix<f64>,
    pub b: Vec<f64>,
    pub q: Vec<f64>,
    pub cones: Vec<SupportedConeT<f64>>,
    /// Label of every row.
    pub tags: Vec<T>,
    /// Number of nonnegative rows (the first rows; the cones follow).
    pub n_nonneg: usize,
}

impl<T> Program<T> {
    /// Final row index of a cone row that [`Assembly::soc3`] returned.
    pub fn soc_row(&self, local: usize) -> usize {
        self.n_nonneg + local
    }
}

/// (row, column, value) of one nonzero.
type Triplet = (u32, u32, f64);

/// Row-by-row collection of the constraint data.
pub(crate) struct Assembly<T> {
    n_var: usize,
    nn: Vec<Triplet>,
    nn_b: Vec<f64>,
    nn_tag: Vec<T>,
    soc: Vec<Triplet>,
    soc_b: Vec<f64>,
    soc_tag: Vec<T>,
}

impl<T: Copy> Assembly<T> {
    /// An empty assembly over `n_var` variables, with room for about `n_nn`
    /// nonnegative rows and `n_soc` cones.
    pub fn new(n_var: usize, n_nn: usize, n_soc: usize) -> Assembly<T> {
        Assembly {
            n_var,
            nn: Vec::with_capacity(n_nn * 4),
            nn_b: Vec::with_capacity(n_nn),
            nn_tag: Vec::with_capacity(n_nn),
            soc: Vec::with_capacity(n_soc * 3 * 3),
            soc_b: Vec::with_capacity(n_soc * 3),
            soc_tag: Vec::with_capacity(n_soc * 3),
        }
    }

    /// e(x) ≤ 0 as a nonnegative row: s = −c − aᵀx ≥ 0. Returns the row index (also
    /// its final index: nonnegative rows come first).
    pub fn le0(&mut self, tag: T, e: Lin) -> usize {
        self.le0_terms(tag, e.terms(), e.c)
    }

    /// Σ a_j·x_j + c ≤ 0 with any number of terms.
    pub fn le0_terms(
        &mut self,
        tag: T,
        terms: impl Iterator<Item = (usize, f64)>,
        c: f64,
    ) -> usize {
        let r = self.nn_b.len();
        for (j, a) in terms {
            self.nn.push((r as u32, j as u32, a));
        }
        self.nn_b.push(-c);
        self.nn_tag.push(tag);
        r
    }

    /// ‖(x1, x2)‖ ≤ t: s = (t, x1, x2) = b − A·x. Returns the local row of t (see
    /// [`Program::soc_row`]).
    pub fn soc3(&mut self, tag: T, t: Lin, x1: Lin, x2: Lin) -> usize {
        let r0 = self.soc_b.len();
        for (i, e) in [t, x1, x2].iter().enumerate() {
            let r = (r0 + i) as u32;
            for (j, a) in e.terms() {
                self.soc.push((r, j as u32, -a));
            }
            self.soc_b.push(e.c);
            self.soc_tag.push(tag);
        }
        r0
    }

    /// The rotated cone x² ≤ y·z (y, z ≥ 0) as ‖(2x, y − z)‖ ≤ y + z.
    pub fn rotated_soc3(&mut self, tag: T, x: Lin, y: Lin, z: Lin) -> usize {
        self.soc3(tag, y + z, x * 2.0, y - z)
    }

    /// The program with objective `q`: triplets to CSC (counting sort by column; rows
    /// were pushed in increasing order, so each column's rows come out sorted).
    pub fn finish(self, q: Vec<f64>) -> Program<T> {
        let m_nn = self.nn_b.len();
        let m = m_nn + self.soc_b.len();
        let n = self.n_var;
        let nnz = self.nn.len() + self.soc.len();
        let all = || {
            self.nn
                .iter()
                .copied()
                .chain(self.soc.iter().map(|&(r, j, a)| (r + m_nn as u32, j, a)))
        };
        let mut colptr = vec![0usize; n + 1];
        for (_, j, _) in all() {
            colptr[j as usize + 1] += 1;
        }
        for j in 0..n {
            colptr[j + 1] += colptr[j];
        }
        let mut next = colptr.clone();
        let mut rowval = vec![0usize; nnz];
        let mut nzval = vec![0.0; nnz];
        for (r, j, a) in all() {
            let p = next[j as usize];
            rowval[p] = r as usize;
            nzval[p] = a;
            next[j as usize] += 1;
        }
        let mut b = self.nn_b;
        b.extend_from_slice(&self.soc_b);
        let mut tags = self.nn_tag;
        tags.extend_from_slice(&self.soc_tag);
        let mut cones = Vec::with_capacity(1 + self.soc_b.len() / 3);
        if m_nn > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(m_nn));
        }
        cones.extend((0..self.soc_b.len() / 3).map(|_| SupportedConeT::SecondOrderConeT(3)));
        Program {
            a: CscMatrix::new(m, n, colptr, rowval, nzval),
            b,
            q,
            cones,
            tags,
            n_nonneg: m_nn,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_become_sorted_csc_with_cones_after_nonnegative_rows() {
        let mut asm: Assembly<u8> = Assembly::new(3, 2, 1);
        // x0 + 2·x2 − 1 ≤ 0
        let r = asm.le0(1, Lin::var(0) + Lin::var(2) * 2.0 - 1.0);
        // ‖(x1, 3)‖ ≤ x0
        let h = asm.soc3(2, Lin::var(0), Lin::var(1), Lin::cst(3.0));
        let _ = asm.le0(3, -Lin::var(1));
        let p = asm.finish(vec![1.0, 0.0, 0.0]);
        assert_eq!((r, p.soc_row(h)), (0, 2));
        assert_eq!(p.a.m, 5);
        assert_eq!(p.b, vec![1.0, 0.0, 0.0, 0.0, 3.0]);
        assert_eq!(p.tags, vec![1, 3, 2, 2, 2]);
        // Column 0: row 0 (+1) and the cone head (row 2, −1).
        assert_eq!(&p.a.rowval[p.a.colptr[0]..p.a.colptr[1]], &[0, 2]);
        assert_eq!(&p.a.nzval[p.a.colptr[0]..p.a.colptr[1]], &[1.0, -1.0]);
        // Column 1: −x1 ≤ 0 (row 1, −1) and the cone's x1 (row 3, −1).
        assert_eq!(&p.a.rowval[p.a.colptr[1]..p.a.colptr[2]], &[1, 3]);
        assert_eq!(p.cones.len(), 2);
        assert!(matches!(p.cones[0], SupportedConeT::NonnegativeConeT(2)));
        assert!(matches!(p.cones[1], SupportedConeT::SecondOrderConeT(3)));
    }
}
