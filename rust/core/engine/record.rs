//! The full record of a run: one row per sample, preallocated for N samples so the loop
//! never allocates. The data is one flat, row-major (N, width) `Vec<f64>`, handed to numpy
//! without a copy.
//!
//! The row holds the paper's pair: the root (`leader`) and, of a formation, its first
//! follower in the scenario's order (`follower`). A formation of `[[robots]]` also fills
//! [`Record::robots`], (N, R, [`ROBOT_ROW`]) in the order of [`ROBOT_FIELDS`], every robot
//! in the scenario's order; for the pair the bindings build the same arrays from the row.

use crate::engine::simulator::{Observer, Sample};
use crate::formation::Tree;

/// Every recorded array, by name and width (the npz file's keys).
pub const FIELDS: [(&str, usize); 27] = [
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
    ("safety_active", 2),
    ("safety_infeasible", 2),
    ("u_leader_received", 2),
    ("link_received", 1),
    ("measured_d", 1),
    ("measured_alpha", 1),
    ("measurement_valid", 1),
];

/// The sum of the widths of `fields`.
const fn width(fields: &[(&str, usize)]) -> usize {
    let mut sum = 0;
    let mut i = 0;
    while i < fields.len() {
        sum += fields[i].1;
        i += 1;
    }
    sum
}

/// Values per sample: the sum of the widths of [`FIELDS`].
pub const ROW: usize = width(&FIELDS);

/// The column offset of each field within a row, in the order of [`FIELDS`].
pub fn offsets() -> [usize; FIELDS.len()] {
    let mut out = [0; FIELDS.len()];
    for i in 1..FIELDS.len() {
        out[i] = out[i - 1] + FIELDS[i - 1].1;
    }
    out
}

/// Every robot's recorded arrays of a formation, by name and width: its pose, front point,
/// input, (d, alpha) and e = (d - d*, wrap(alpha - alpha*)) to its leader, det B (NaN for
/// the root), whether its safety filter changed its command and whether it had to brake,
/// its leader's input as its feed-forward used it and whether a message of it arrived, the
/// (d, alpha) its law used and whether a new measurement reached the law (`[sensor]`).
pub const ROBOT_FIELDS: [(&str, usize); 14] = [
    ("poses", 3),
    ("fronts", 2),
    ("u", 2),
    ("d", 1),
    ("alpha", 1),
    ("e_eta", 2),
    ("det_b", 1),
    ("safety_active", 1),
    ("safety_infeasible", 1),
    ("u_received", 2),
    ("link_received", 1),
    ("measured_d", 1),
    ("measured_alpha", 1),
    ("measurement_valid", 1),
];

/// Values per robot and sample: the sum of the widths of [`ROBOT_FIELDS`].
pub const ROBOT_ROW: usize = width(&ROBOT_FIELDS);

/// The most values a full record may hold (about 3 GB).
pub const MAX_RECORD_VALUES: u64 = 400_000_000;

/// The record: one row of [`ROW`] values per sample, in the order of [`FIELDS`], in one
/// preallocated row-major buffer (N, ROW). One sequential write stream per sample is what
/// makes recording cheap; numpy sees each field as a view of its columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub data: Vec<f64>,
    pub len: usize,
    /// a formation's (N, R, ROBOT_ROW) values; empty for the pair
    pub robots: Vec<f64>,
    /// the robots of `robots`' rows (0 for the pair)
    pub n_robots: usize,
    /// the robots of the row's `leader` and `follower`
    root: usize,
    follower: usize,
    /// which robots have a leader
    followers: Vec<bool>,
}

impl Record {
    /// An empty record of the robots of `tree` (`pair`: no formation arrays) with room for
    /// `capacity` samples.
    pub fn new(tree: &Tree, pair: bool, capacity: usize) -> Self {
        let n_robots = if pair { 0 } else { tree.len() };
        Record {
            data: Vec::with_capacity(ROW * capacity),
            len: 0,
            robots: Vec::with_capacity(ROBOT_ROW * n_robots * capacity),
            n_robots,
            root: tree.root(),
            follower: tree.first_follower(),
            followers: tree.leaders.iter().map(Option::is_some).collect(),
        }
    }

    /// The values a record of `samples` samples of `robots` robots holds.
    pub fn values(samples: u64, robots: usize, pair: bool) -> u64 {
        let per_sample = ROW as u64 + if pair { 0 } else { (ROBOT_ROW * robots) as u64 };
        samples.saturating_mul(per_sample)
    }

    /// Field `name` at sample k, if both exist.
    pub fn get(&self, name: &str, k: usize) -> Option<&[f64]> {
        let i = FIELDS.iter().position(|&(n, _)| n == name)?;
        let start = k.checked_mul(ROW)? + offsets()[i];
        (k < self.len).then(|| &self.data[start..start + FIELDS[i].1])
    }
}

/// A flag as a recorded value: 1.0 or 0.0.
fn flag(on: bool) -> f64 {
    f64::from(u8::from(on))
}

impl Observer<f64> for Record {
    #[inline(always)]
    fn observe(&mut self, s: &Sample<'_, f64>, _live: bool) {
        let (l, f) = (&s.robots[self.root], &s.robots[self.follower]);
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
            flag(f.singular),
            l.measured.x,
            l.measured.y,
            l.measured.theta,
            f.measured.x,
            f.measured.y,
            f.measured.theta,
            flag(l.safety_active),
            flag(f.safety_active),
            flag(l.safety_infeasible),
            flag(f.safety_infeasible),
            f.u_received[0],
            f.u_received[1],
            flag(f.link_received),
            f.measured_d,
            f.measured_alpha,
            flag(f.measurement_valid),
        ];
        self.data.extend_from_slice(&row);
        for (r, &follower) in s.robots.iter().zip(&self.followers).take(self.n_robots) {
            let p = r.pose;
            // the root's e is its tracking error, not an e_eta
            let e = if follower { [r.e[0], r.e[1]] } else { [f64::NAN; 2] };
            let robot: [f64; ROBOT_ROW] = [
                p.x,
                p.y,
                p.theta,
                r.front[0],
                r.front[1],
                r.u[0],
                r.u[1],
                r.d,
                r.alpha,
                e[0],
                e[1],
                r.det_b,
                flag(r.safety_active),
                flag(r.safety_infeasible),
                r.u_received[0],
                r.u_received[1],
                flag(r.link_received),
                r.measured_d,
                r.measured_alpha,
                flag(r.measurement_valid),
            ];
            self.robots.extend_from_slice(&robot);
        }
        self.len += 1;
    }
}
