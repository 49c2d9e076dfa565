//! The full record of a run: one row per sample, every array preallocated for N samples
//! so the loop never allocates. Arrays are flat, row-major (N, width) `Vec<f64>`, ready to be
//! handed to numpy without a copy.

use crate::simulator::{Observer, Sample};

/// Every recorded array, by name and width (the npz file's keys).
pub const FIELDS: [(&str, usize); 18] = [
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
];

/// The record: `columns[i]` holds field `FIELDS[i]`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub columns: Vec<Vec<f64>>,
    pub len: usize,
}

impl Record {
    /// An empty record with room for `capacity` samples.
    pub fn with_capacity(capacity: usize) -> Self {
        Record {
            columns: FIELDS
                .iter()
                .map(|&(_, w)| Vec::with_capacity(w * capacity))
                .collect(),
            len: 0,
        }
    }

    /// The flat array of `name` and its width, if it is a field.
    pub fn field(&self, name: &str) -> Option<(&[f64], usize)> {
        FIELDS
            .iter()
            .position(|&(n, _)| n == name)
            .map(|i| (self.columns[i].as_slice(), FIELDS[i].1))
    }
}

impl Observer for Record {
    #[inline]
    fn observe(&mut self, s: &Sample) {
        let (l, f) = (s.leader, s.follower.control);
        let rows: [&[f64]; 18] = [
            &[s.t],
            &s.leader_pose.to_array(),
            &s.follower_pose.to_array(),
            s.reference.as_slice(),
            s.leader_front.as_slice(),
            s.follower_front.as_slice(),
            &[s.relative.d],
            &[s.relative.alpha],
            s.e_leader.as_slice(),
            s.e_eta.as_slice(),
            l.u.as_slice(),
            f.u.as_slice(),
            l.sigma.as_slice(),
            f.sigma.as_slice(),
            l.nu.as_slice(),
            f.nu.as_slice(),
            &[s.follower.det_b],
            &[f64::from(u8::from(s.follower.singular))],
        ];
        for (column, row) in self.columns.iter_mut().zip(rows) {
            column.extend_from_slice(row);
        }
        self.len += 1;
    }
}
