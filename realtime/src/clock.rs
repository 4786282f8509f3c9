//! Cycle schedules for periodic components that must keep exact time.
//!
//! A component that stamps or evaluates trajectories (the motion generator, the simulated
//! robot) needs the *release* time of its cycle, not the jittery time it woke up at, and must
//! account for releases the scheduler skipped. [`CycleClock`] is that schedule: one per
//! component, advanced once per `update`.
//!
//! ```
//! use kiste_realtime::clock::{CycleClock, Ticks};
//! const P: u64 = 12_000_000;
//! let mut clock = CycleClock::new(P);
//! assert_eq!(clock.advance(1_000_000, false), Ticks { first: 0, count: 1 });
//! // woke up 40 µs late: still tick 1, stamped on the grid
//! assert_eq!(clock.advance(1_000_000 + P + 40_000, false), Ticks { first: 1, count: 1 });
//! assert_eq!(clock.time_of(1), 1_000_000 + P);
//! // the scheduler skipped a release: two ticks are due at once
//! assert_eq!(clock.advance(1_000_000 + 3 * P + 10_000, false).count, 2);
//! ```

/// A periodic component's own cycle schedule: tick `k` is at `origin + k·period` on
/// `CLOCK_MONOTONIC`.
///
/// The runtime wakes the loop on an absolute schedule, but late by a varying latency, and
/// skips releases after an overrun. Using the wake-up time as the cycle's time would put
/// that jitter into every set-point written or evaluated (at 1.8 rad/s, 50 µs of jitter is 0.09 mrad,
/// a velocity error of 7.5 mrad/s per 12 ms cycle); the schedule has none. [`advance`]
/// returns the ticks that are due at a wake-up: one normally, several after skipped
/// releases (caught up so simulated time keeps pace), and re-anchors the schedule after a
/// stall longer than [`MAX_CATCH_UP`] ticks.
///
/// [`advance`]: CycleClock::advance
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CycleClock {
    period_ns: u64,
    origin_ns: u64,
    last: u64,
    started: bool,
    slips: u64,
}

/// Most ticks caught up at one wake-up; a longer stall re-anchors the schedule.
pub const MAX_CATCH_UP: u64 = 25;

/// The ticks due at one wake-up: indices `first .. first + count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ticks {
    /// Index of the first due tick.
    pub first: u64,
    /// Number of due ticks (at least 1).
    pub count: u64,
}

impl CycleClock {
    /// A schedule with `period_ns` (> 0) that starts at the first [`advance`](Self::advance).
    pub fn new(period_ns: u64) -> Self {
        CycleClock {
            period_ns: period_ns.max(1),
            origin_ns: 0,
            last: 0,
            started: false,
            slips: 0,
        }
    }

    /// Forgets the schedule; the next `advance` starts a new one.
    pub fn reset(&mut self) {
        self.started = false;
        self.last = 0;
    }

    /// The period (ns).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Times the schedule was re-anchored after a stall.
    pub fn slips(&self) -> u64 {
        self.slips
    }

    /// Time of tick `k` (ns).
    pub fn time_of(&self, k: u64) -> u64 {
        self.origin_ns.wrapping_add(k.wrapping_mul(self.period_ns))
    }

    /// The ticks due at `now_ns`. `may_adapt` allows moving the schedule earlier when a
    /// wake-up comes before the next tick (the first wake-up was later than usual); pass it
    /// only while nothing moves, because it shifts the time base by the difference.
    pub fn advance(&mut self, now_ns: u64, may_adapt: bool) -> Ticks {
        if !self.started {
            self.started = true;
            self.origin_ns = now_ns;
            self.last = 0;
            return Ticks { first: 0, count: 1 };
        }
        let next = self.last + 1;
        let nominal = self.time_of(next);
        if now_ns < nominal {
            if may_adapt {
                self.origin_ns = now_ns.saturating_sub(next * self.period_ns);
            }
            self.last = next;
            return Ticks {
                first: next,
                count: 1,
            };
        }
        let target = (now_ns - self.origin_ns) / self.period_ns;
        let count = target - self.last;
        if count > MAX_CATCH_UP {
            self.slips += 1;
            self.origin_ns = now_ns.saturating_sub(next * self.period_ns);
            self.last = next;
            return Ticks {
                first: next,
                count: 1,
            };
        }
        self.last = target;
        Ticks { first: next, count }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 12_000_000;

    #[test]
    fn clock_runs_one_tick_per_wakeup_and_catches_up_skipped_ones() {
        let mut c = CycleClock::new(P);
        let t0 = 1_000_000_000;
        assert_eq!(c.advance(t0 + 50_000, false), Ticks { first: 0, count: 1 });
        // jittered wake-ups: one tick each, on the grid
        for k in 1..10u64 {
            let jitter = (k % 3) * 40_000;
            let ticks = c.advance(t0 + k * P + jitter, false);
            assert_eq!(ticks, Ticks { first: k, count: 1 });
            assert_eq!(c.time_of(k), t0 + 50_000 + k * P);
        }
        // the scheduler skipped ticks 10 and 11: three ticks are due at once
        assert_eq!(
            c.advance(t0 + 12 * P + 60_000, false),
            Ticks {
                first: 10,
                count: 3
            }
        );
        assert_eq!(
            c.advance(t0 + 13 * P + 60_000, false),
            Ticks {
                first: 13,
                count: 1
            }
        );
        // a stall beyond MAX_CATCH_UP re-anchors the schedule
        let late = t0 + (14 + MAX_CATCH_UP + 5) * P;
        assert_eq!(
            c.advance(late, false),
            Ticks {
                first: 14,
                count: 1
            }
        );
        assert_eq!(c.slips(), 1);
        assert_eq!(c.time_of(14), late);
    }

    #[test]
    fn clock_adapts_earlier_only_when_allowed() {
        let mut c = CycleClock::new(P);
        c.advance(5 * P + 3_000_000, false); // a late first wake-up: origin 3 ms off
        assert_eq!(c.advance(6 * P + 10_000, false).count, 1);
        assert_eq!(c.time_of(1), 6 * P + 3_000_000, "not adapted");
        assert_eq!(c.advance(7 * P + 10_000, true).count, 1);
        assert_eq!(c.time_of(2), 7 * P + 10_000, "adapted to the early wake-up");
        assert_eq!(
            c.advance(8 * P + 20_000, false),
            Ticks { first: 3, count: 1 }
        );
    }
}
