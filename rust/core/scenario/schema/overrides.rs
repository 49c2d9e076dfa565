//! [`Overrides`]: the keys a robot of `[[robots]]` gives for itself over a section of its
//! role (`[leader]`, `[follower]`, `[disturbance.follower]`, ...); the others take the
//! section's values when a run is set up.

use super::{Facts, LeafMut, LeafRef, Section};

/// Values given for some keys of section `S`; the other keys take a default section's
/// values when the robot is set up ([`Overrides::over`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Overrides<S> {
    values: S,
    given: Vec<bool>,
}

impl<S: Section + Clone> Default for Overrides<S> {
    fn default() -> Self {
        Overrides { values: S::default(), given: vec![false; S::FACTS.len()] }
    }
}

impl<S: Section + Clone> Overrides<S> {
    /// Whether no key is given.
    pub fn is_empty(&self) -> bool {
        !self.given.contains(&true)
    }

    /// Every given key's facts and value, in the section's order.
    pub fn given(&self) -> impl Iterator<Item = (&'static Facts, LeafRef<'_>)> {
        S::FACTS
            .iter()
            .zip(S::FIELDS)
            .zip(&self.given)
            .filter(|(_, given)| **given)
            .map(|((facts, field), _)| (facts, (field.get)(&self.values)))
    }

    /// The facts of key `name`, if the section has it.
    pub fn facts(name: &str) -> Option<&'static Facts> {
        S::find(name).map(|(_, facts)| facts)
    }

    /// Key `name`'s slot, to write; it counts as given from now on. A key not given before
    /// starts from `defaults`' value (the section it overrides, so that a vector's component
    /// set alone keeps the other components the robot's run used).
    pub fn slot(&mut self, name: &str, defaults: &S) -> Option<LeafMut<'_>> {
        let (i, _) = S::find(name)?;
        if !self.given[i] {
            copy_leaf((S::FIELDS[i].get)(defaults), (S::FIELDS[i].get_mut)(&mut self.values));
            self.given[i] = true;
        }
        Some((S::FIELDS[i].get_mut)(&mut self.values))
    }

    /// `defaults` with the given keys replaced.
    pub fn over(&self, defaults: &S) -> S {
        let mut out = defaults.clone();
        for (field, _) in S::FIELDS.iter().zip(&self.given).filter(|(_, given)| **given) {
            copy_leaf((field.get)(&self.values), (field.get_mut)(&mut out));
        }
        out
    }
}

/// Writes a value read from one section into the same key of another.
fn copy_leaf(from: LeafRef<'_>, to: LeafMut<'_>) {
    match (from, to) {
        (LeafRef::Float(x), LeafMut::Float(y)) => *y = x,
        (LeafRef::Vector(xs), LeafMut::Vector(ys)) => ys.copy_from_slice(xs),
        (LeafRef::Int(n), LeafMut::U64(m)) => *m = n,
        (LeafRef::Int(n), LeafMut::U32(m)) => *m = u32::try_from(n).unwrap_or(u32::MAX),
        (LeafRef::Choice(i), LeafMut::Choice(slot)) => slot.set_index(i),
        (LeafRef::Bool(b), LeafMut::Bool(c)) => *c = b,
        (LeafRef::Text(s), LeafMut::Text(t)) => s.clone_into(t),
        (LeafRef::Points(p), LeafMut::Points(q)) => p.clone_into(q),
        _ => {}
    }
}
