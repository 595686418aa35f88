//! Interleaved rounds: Terrane and each peer take turns on the same inputs, so a machine
//! whose speed drifts over minutes moves every contender's times alike and the ratio of
//! each round stays fair.

use crate::bench::stats::median;
use serde::Serialize;
use std::time::Instant;

/// One contender: a name and a run over the shared inputs that returns its work counts
/// (hits, or pairs per frame) for the agreement check.
pub struct Contender<'a> {
    /// Key in the report (`obvhs_cwbvh`, `broccoli`, …).
    pub name: &'static str,
    /// One timed run.
    pub run: Box<dyn FnMut() -> Vec<u64> + 'a>,
}

impl<'a> Contender<'a> {
    /// A contender from a closure.
    pub fn new(name: &'static str, run: impl FnMut() -> Vec<u64> + 'a) -> Self {
        Self {
            name,
            run: Box::new(run),
        }
    }
}

/// What [`interleave`] measured for one contender.
#[derive(Clone, Debug)]
pub struct Timings {
    /// The contender's name.
    pub name: &'static str,
    /// Wall time of each round's run, milliseconds.
    pub ms: Vec<f64>,
    /// Work counts of each round's run.
    pub counts: Vec<Vec<u64>>,
}

/// A peer against Terrane over interleaved rounds; ratio = peer time / Terrane time in
/// the same round (above 1: Terrane is faster).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct PeerRatio {
    /// Median over rounds of the per-round ratio.
    pub ratio_median: f64,
    /// Smallest per-round ratio.
    pub ratio_min: f64,
    /// Largest per-round ratio.
    pub ratio_max: f64,
    /// Rounds.
    pub rounds: usize,
    /// The peer's median time per run, milliseconds.
    pub peer_ms_median: f64,
    /// Terrane's median time per run, milliseconds.
    pub terrane_ms_median: f64,
}

impl PeerRatio {
    /// The ratio of `peer` to `terrane`, round by round (both from one [`interleave`]).
    pub fn of(peer: &Timings, terrane: &Timings) -> Self {
        let r: Vec<f64> = peer
            .ms
            .iter()
            .zip(&terrane.ms)
            .map(|(p, t)| p / t.max(1e-9))
            .collect();
        Self {
            ratio_median: median(&r),
            ratio_min: r.iter().copied().fold(f64::INFINITY, f64::min),
            ratio_max: r.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            rounds: r.len(),
            peer_ms_median: median(&peer.ms),
            terrane_ms_median: median(&terrane.ms),
        }
    }
}

/// Run `rounds` rounds after one untimed warm-up run each. Every round runs each
/// contender once, in list order on even rounds and reversed on odd ones (so no
/// contender always runs right after the same neighbour). Returns the timings in list
/// order.
pub fn interleave(contenders: &mut [Contender<'_>], rounds: usize) -> Vec<Timings> {
    let mut out: Vec<Timings> = contenders
        .iter()
        .map(|c| Timings {
            name: c.name,
            ms: Vec::with_capacity(rounds),
            counts: Vec::with_capacity(rounds),
        })
        .collect();
    for c in contenders.iter_mut() {
        std::hint::black_box((c.run)());
    }
    let n = contenders.len();
    for round in 0..rounds {
        for k in 0..n {
            let i = if round % 2 == 0 { k } else { n - 1 - k };
            let t0 = Instant::now();
            let counts = std::hint::black_box((contenders[i].run)());
            out[i].ms.push(t0.elapsed().as_secs_f64() * 1e3);
            out[i].counts.push(counts);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_alternate_and_ratios_follow_the_times() {
        let order = std::cell::RefCell::new(Vec::new());
        let mut cs = vec![
            Contender::new("a", || {
                order.borrow_mut().push('a');
                vec![1]
            }),
            Contender::new("b", || {
                order.borrow_mut().push('b');
                std::thread::sleep(std::time::Duration::from_millis(2));
                vec![2]
            }),
        ];
        let t = interleave(&mut cs, 4);
        drop(cs);
        // Warm-up a b, then a b | b a | a b | b a.
        assert_eq!(order.into_inner().iter().collect::<String>(), "ababbaabba");
        assert_eq!(t[0].ms.len(), 4);
        assert_eq!(t[1].counts, vec![vec![2]; 4]);
        let r = PeerRatio::of(&t[1], &t[0]);
        assert_eq!(r.rounds, 4);
        assert!(r.ratio_min > 1.0, "the sleeping peer is slower: {r:?}");
        assert!(r.ratio_min <= r.ratio_median && r.ratio_median <= r.ratio_max);
    }
}
