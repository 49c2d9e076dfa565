//! The network link from a leader to a follower (`[link]`; docs/model.md, "Latency and
//! links"): the leader's input u_L, for the follower's feed-forward, sent every
//! `interval`-th sample, delayed by `latency` samples and a jitter of 0 ..= `jitter` more
//! (uniform, per message), never delivered before an older message, lost with a probability
//! that a two-state Gilbert-Elliott chain sets (good: `loss`, bad: `loss_bad`; per message
//! the chain moves good -> bad with `p_good_bad`, bad -> good with `p_bad_good`, before the
//! loss is drawn). Between messages the follower holds the last one it received or
//! extrapolates the last two; before the first, it uses zero.
//!
//! One [`Link`] per lane (a run's draws come from its own stream, whatever lane it occupies);
//! the queue of messages in flight is sized at setup.

use std::collections::VecDeque;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::random::unit_interval;
use crate::scenario::rules::{delay_samples, message_interval};
use crate::scenario::{LinkSpec, Predict};

/// A message of the leader: u_L of sample `sent`, delivered at sample `arrives`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Message {
    sent: u64,
    arrives: u64,
    u: [f64; 2],
}

/// What the follower uses at a sample, and whether a message arrived at it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    /// u_L as the follower knows it (held, extrapolated, or zero before the first message)
    pub u: [f64; 2],
    /// whether a new message arrived at this sample
    pub fresh: bool,
}

/// One run's link from a leader to one follower.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    latency: u64,
    jitter: u64,
    interval: u64,
    loss_good: f64,
    loss_bad: f64,
    p_good_bad: f64,
    p_bad_good: f64,
    predict: Predict,
    /// whether any draw is needed (loss, bursts or jitter)
    random: bool,
    rng: ChaCha8Rng,
    bad: bool,
    in_flight: VecDeque<Message>,
    last: Option<Message>,
    before_last: Option<Message>,
}

impl Link {
    /// The link of `spec` at sampling period `ts` [s] (the rules hold: whole samples).
    pub fn new(spec: &LinkSpec, ts: f64, rng: ChaCha8Rng) -> Self {
        let (latency, jitter) = (delay_samples(spec.latency, ts), delay_samples(spec.jitter, ts));
        let interval = message_interval(spec.rate, ts);
        // messages in flight were sent in the last latency + jitter samples, one every interval
        let capacity = ((latency + jitter) / interval + 2) as usize;
        Link {
            latency,
            jitter,
            interval,
            loss_good: spec.loss,
            loss_bad: spec.loss_bad,
            p_good_bad: spec.p_good_bad,
            p_bad_good: spec.p_bad_good,
            predict: spec.predict,
            random: spec.loss > 0.0 || spec.p_good_bad > 0.0 || jitter > 0,
            rng,
            bad: false,
            in_flight: VecDeque::with_capacity(capacity),
            last: None,
            before_last: None,
        }
    }

    /// Whether a link of `spec` delivers every input at its own sample, unchanged.
    pub fn is_ideal(spec: &LinkSpec) -> bool {
        spec.latency == 0.0 && spec.jitter == 0.0 && spec.loss == 0.0 && spec.p_good_bad == 0.0 && spec.rate == 0.0
    }

    /// Sample k: the leader's input of this sample is `u` (sent if k is a sending sample);
    /// returns what the follower uses.
    pub fn step(&mut self, k: u64, u: [f64; 2]) -> Received {
        if k.is_multiple_of(self.interval) {
            self.send(k, u);
        }
        let mut fresh = false;
        while let Some(m) = self.in_flight.front().copied().filter(|m| m.arrives <= k) {
            self.in_flight.pop_front();
            (self.before_last, self.last, fresh) = (self.last, Some(m), true);
        }
        Received { u: self.known(k), fresh }
    }

    /// One message of sample k through the channel: three draws per message when the link
    /// is random (the chain's move, the loss, the jitter), so the stream advances alike
    /// whatever happens.
    fn send(&mut self, k: u64, u: [f64; 2]) {
        let (mut lost, mut extra) = (false, 0);
        if self.random {
            let (chain, loss, wait) = (self.draw(), self.draw(), self.draw());
            self.bad = if self.bad { chain >= self.p_bad_good } else { chain < self.p_good_bad };
            lost = loss < if self.bad { self.loss_bad } else { self.loss_good };
            extra = ((wait * (self.jitter + 1) as f64) as u64).min(self.jitter);
        }
        if lost {
            return;
        }
        // never before an older message: the queue stays in order of sending
        let after = self.in_flight.back().map_or(0, |m| m.arrives);
        self.in_flight.push_back(Message { sent: k, arrives: (k + self.latency + extra).max(after), u });
    }

    fn draw(&mut self) -> f64 {
        unit_interval(self.rng.next_u64())
    }

    /// u_L at sample k from the messages received: zero before the first; the last one
    /// (hold), or the line through the last two at their send times (extrapolate).
    fn known(&self, k: u64) -> [f64; 2] {
        match (self.last, self.before_last, self.predict) {
            (None, _, _) => [0.0; 2],
            (Some(a), Some(b), Predict::Extrapolate) => {
                let slope = (k - a.sent) as f64 / (a.sent - b.sent) as f64;
                [a.u[0] + slope * (a.u[0] - b.u[0]), a.u[1] + slope * (a.u[1] - b.u[1])]
            }
            (Some(a), _, _) => a.u,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::stream;

    fn spec(f: impl FnOnce(&mut LinkSpec)) -> LinkSpec {
        let mut s = LinkSpec::default();
        f(&mut s);
        s
    }

    /// u_L of sample k in these tests.
    fn input(k: u64) -> [f64; 2] {
        [k as f64, 0.5 * k as f64]
    }

    #[test]
    fn an_ideal_link_delivers_every_input_at_its_sample() {
        let mut link = Link::new(&LinkSpec::default(), 0.01, stream(0, 9));
        assert!(Link::is_ideal(&LinkSpec::default()));
        for k in 0..50 {
            assert_eq!(link.step(k, input(k)), Received { u: input(k), fresh: true });
        }
    }

    #[test]
    fn latency_and_rate_deliver_the_last_sent_input_late() {
        // ts 0.01: latency 3 samples, a message every 4th sample
        let mut link = Link::new(&spec(|s| (s.latency, s.rate) = (0.03, 25.0)), 0.01, stream(0, 9));
        for k in 0..60u64 {
            let got = link.step(k, input(k));
            // the newest message sent at a multiple of 4 at or before k - 3
            let expected = if k < 3 { [0.0; 2] } else { input((k - 3) / 4 * 4) };
            assert_eq!(got.u, expected, "k {k}");
            assert_eq!(got.fresh, k >= 3 && (k - 3) % 4 == 0, "k {k}");
        }
    }

    #[test]
    fn extrapolation_is_exact_on_a_ramp() {
        let mut link = Link::new(
            &spec(|s| (s.latency, s.rate, s.predict) = (0.02, 20.0, Predict::Extrapolate)),
            0.01,
            stream(0, 9),
        );
        for k in 0..60u64 {
            let got = link.step(k, input(k));
            // from the second message on (sent at 5, received at 7) the ramp is known exactly
            if k >= 7 {
                assert!((got.u[0] - k as f64).abs() < 1e-12 && (got.u[1] - 0.5 * k as f64).abs() < 1e-12, "k {k}");
            }
        }
    }

    #[test]
    fn a_lost_link_delivers_nothing_and_loss_takes_its_share() {
        let mut never = Link::new(&spec(|s| s.loss = 1.0), 0.01, stream(0, 9));
        assert!((0..100).all(|k| never.step(k, input(k)) == Received { u: [0.0; 2], fresh: false }));
        let mut some = Link::new(&spec(|s| s.loss = 0.3), 0.01, stream(5, 9));
        let n = 20_000;
        let received = (0..n).filter(|&k| some.step(k, input(k)).fresh).count();
        // 20,000 Bernoulli(0.7) draws: the share is within 0.02 with overwhelming probability
        assert!((received as f64 / n as f64 - 0.7).abs() < 0.02, "{received}");
    }

    #[test]
    fn bursts_lose_runs_of_messages_at_the_chains_stationary_share() {
        // good -> bad 0.05, bad -> good 0.2: bad 0.05 / 0.25 = 20% of messages, all lost there
        let mut link = Link::new(&spec(|s| (s.p_good_bad, s.p_bad_good) = (0.05, 0.2)), 0.01, stream(1, 9));
        let n = 100_000u64;
        let fresh: Vec<bool> = (0..n).map(|k| link.step(k, input(k)).fresh).collect();
        let lost = fresh.iter().filter(|f| !**f).count() as f64 / n as f64;
        assert!((lost - 0.2).abs() < 0.02, "{lost}");
        // mean burst length 1 / p_bad_good = 5
        let bursts = fresh.windows(2).filter(|w| w[0] && !w[1]).count() as f64;
        let mean = lost * n as f64 / bursts;
        assert!((mean - 5.0).abs() < 0.5, "{mean}");
    }

    #[test]
    fn jitter_never_reorders_and_stays_within_its_bound() {
        let mut link = Link::new(&spec(|s| (s.latency, s.jitter) = (0.02, 0.05)), 0.01, stream(2, 9));
        let mut newest_sent = 0.0;
        for k in 0..5_000u64 {
            let got = link.step(k, input(k));
            if k >= 2 + 5 {
                // what is known was sent within latency + jitter of now
                assert!(got.u[0] >= (k - 7) as f64, "k {k}: {:?}", got.u);
            }
            assert!(got.u[0] <= (k.saturating_sub(2)) as f64);
            // never an older message after a newer one
            assert!(got.u[0] >= newest_sent, "k {k}");
            newest_sent = got.u[0];
        }
        assert!(link.in_flight.capacity() >= link.in_flight.len());
    }
}
