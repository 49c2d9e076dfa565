//! The full record of a run: one row per sample, preallocated for N samples so the loop
//! never allocates. The data is one flat, row-major (N, width) `Vec<f64>`, handed to numpy
//! without a copy.

use crate::engine::simulator::{Observer, Sample};

/// Every recorded array, by name and width (the npz file's keys).
pub const FIELDS: [(&str, usize); 20] = [
    ("t", 1),
    ("leader", 3),
    ("follower", 3),
    ("reference", 2),
    ("leader_front", 2),
    ("follower_front", 2),
    ("d", 1),
    ("alpha", 1),
    ("e_leader", 2),
    ("e_eta", 2),
    ("u_leader", 2),
    ("u_follower", 2),
    ("sigma_leader", 2),
    ("sigma_follower", 2),
    ("nu_leader", 2),
    ("nu_follower", 2),
    ("det_b", 1),
    ("singular", 1),
    ("measured_leader", 3),
    ("measured_follower", 3),
];

/// Values per sample: the sum of the widths of [`FIELDS`].
pub const ROW: usize = {
    let mut sum = 0;
    let mut i = 0;
    while i < FIELDS.len() {
        sum += FIELDS[i].1;
        i += 1;
    }
    sum
};

/// The column offset of each field within a row, in the order of [`FIELDS`].
pub fn offsets() -> [usize; FIELDS.len()] {
    let mut out = [0; FIELDS.len()];
    for i in 1..FIELDS.len() {
        out[i] = out[i - 1] + FIELDS[i - 1].1;
    }
    out
}

/// The record: one row of [`ROW`] values per sample, in the order of [`FIELDS`], in one
/// preallocated row-major buffer (N, ROW). One sequential write stream per sample is what
/// makes recording cheap; numpy sees each field as a view of its columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub data: Vec<f64>,
    pub len: usize,
}

impl Record {
    /// An empty record with room for `capacity` samples.
    pub fn with_capacity(capacity: usize) -> Self {
        Record { data: Vec::with_capacity(ROW * capacity), len: 0 }
    }

    /// Field `name` at sample k, if both exist.
    pub fn get(&self, name: &str, k: usize) -> Option<&[f64]> {
        let i = FIELDS.iter().position(|&(n, _)| n == name)?;
        let start = k.checked_mul(ROW)? + offsets()[i];
        (k < self.len).then(|| &self.data[start..start + FIELDS[i].1])
    }
}

impl Observer<f64> for Record {
    #[inline(always)]
    fn observe(&mut self, s: &Sample<'_, f64>, _live: bool) {
        let (l, f) = (&s.robots[0], &s.robots[1]);
        let (lp, fp) = (l.pose, f.pose);
        let row: [f64; ROW] = [
            s.t,
            lp.x,
            lp.y,
            lp.theta,
            fp.x,
            fp.y,
            fp.theta,
            s.reference[0],
            s.reference[1],
            l.front[0],
            l.front[1],
            f.front[0],
            f.front[1],
            f.d,
            f.alpha,
            l.e[0],
            l.e[1],
            f.e[0],
            f.e[1],
            l.u[0],
            l.u[1],
            f.u[0],
            f.u[1],
            l.sigma[0],
            l.sigma[1],
            f.sigma[0],
            f.sigma[1],
            l.nu[0],
            l.nu[1],
            f.nu[0],
            f.nu[1],
            f.det_b,
            f64::from(u8::from(f.singular)),
            l.measured.x,
            l.measured.y,
            l.measured.theta,
            f.measured.x,
            f.measured.y,
            f.measured.theta,
        ];
        self.data.extend_from_slice(&row);
        self.len += 1;
    }
}
