use serde::{Deserialize, Serialize};
use std::ops::{Add, Sub};

/// A time or duration in nanoseconds on the log's clock.
///
/// Live runs use nanoseconds since the Unix epoch; simulated runs start at
/// zero. `i64` nanoseconds cover ±292 years, so no time in a match overflows.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(transparent)]
pub struct TimeNs(pub i64);

impl TimeNs {
    /// Zero, the start of a simulated run.
    pub const ZERO: TimeNs = TimeNs(0);

    /// From whole milliseconds.
    pub const fn from_millis(ms: i64) -> TimeNs {
        TimeNs(ms * 1_000_000)
    }

    /// From whole microseconds.
    pub const fn from_micros(us: i64) -> TimeNs {
        TimeNs(us * 1_000)
    }

    /// From whole seconds.
    pub const fn from_secs(s: i64) -> TimeNs {
        TimeNs(s * 1_000_000_000)
    }

    /// In seconds, for display and rates (never for state that feeds outputs).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// As the unsigned nanoseconds an MCAP record carries; times before zero clamp to zero.
    pub fn as_mcap_ns(self) -> u64 {
        self.0.max(0) as u64
    }

    /// From an MCAP record's unsigned nanoseconds; values past `i64::MAX` saturate.
    pub fn from_mcap_ns(ns: u64) -> TimeNs {
        TimeNs(i64::try_from(ns).unwrap_or(i64::MAX))
    }
}

impl Add for TimeNs {
    type Output = TimeNs;
    fn add(self, rhs: TimeNs) -> TimeNs {
        TimeNs(self.0.saturating_add(rhs.0))
    }
}

impl Sub for TimeNs {
    type Output = TimeNs;
    fn sub(self, rhs: TimeNs) -> TimeNs {
        TimeNs(self.0.saturating_sub(rhs.0))
    }
}

impl std::fmt::Display for TimeNs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.6} s", self.as_secs_f64())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// MCAP timestamps round-trip for every non-negative time.
        #[test]
        fn mcap_round_trip(ns in 0i64..i64::MAX) {
            prop_assert_eq!(TimeNs::from_mcap_ns(TimeNs(ns).as_mcap_ns()), TimeNs(ns));
        }

        /// Arithmetic saturates instead of wrapping, so absurd inputs never panic.
        #[test]
        fn add_sub_never_panic(a in any::<i64>(), b in any::<i64>()) {
            let _ = TimeNs(a) + TimeNs(b);
            let _ = TimeNs(a) - TimeNs(b);
        }
    }

    #[test]
    fn unit_constructors_agree() {
        assert_eq!(TimeNs::from_secs(2), TimeNs::from_millis(2000));
        assert_eq!(TimeNs::from_millis(3), TimeNs::from_micros(3000));
        assert_eq!(TimeNs(-5).as_mcap_ns(), 0);
        assert_eq!(TimeNs::from_mcap_ns(u64::MAX), TimeNs(i64::MAX));
    }
}
