//! Numbers that change every frame, shown at a rate people can read.
//!
//! The state, the torque, `V` and the overlay's clock change at every hold. Laid out anew at
//! every frame they flicker faster than anyone reads them, and each new string costs egui a
//! text shaping (about a tenth of the page's frame in the e2e profile). A [`Readout`]
//! keeps its text for [`READOUT_PERIOD_S`] of the UI's clock while the simulation runs;
//! unchanged text is then laid out from egui's galley cache. While the clock stands still
//! (paused, fallen: `SimHarness::clock_stands_still`) it follows every frame, so a single
//! step or a push shows at once.

/// How long a running readout keeps its text (s of the UI's clock: 5 Hz).
pub const READOUT_PERIOD_S: f64 = 0.2;

/// A value shown for up to [`READOUT_PERIOD_S`]: see the module's text.
#[derive(Clone, Debug, Default)]
pub struct Readout<T> {
    shown: Option<(f64, T)>,
}

impl<T> Readout<T> {
    /// The value to show at UI time `now_s`: `make()`'s, made afresh when `follow` (the
    /// simulation's clock stands still), when the last one was made [`READOUT_PERIOD_S`]
    /// or more ago, or when the UI's clock went back; else the last one made.
    pub fn get(&mut self, now_s: f64, follow: bool, make: impl FnOnce() -> T) -> &T {
        let fresh = matches!(&self.shown,
            Some((at, _)) if !follow && now_s >= *at && now_s - *at < READOUT_PERIOD_S);
        if !fresh {
            self.shown = None;
        }
        &self.shown.get_or_insert_with(|| (now_s, make())).1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_running_readout_keeps_its_text_for_its_period_and_a_still_one_follows() {
        let mut r = Readout::default();
        let mut made = 0;
        let mut at = |r: &mut Readout<i32>, t: f64, follow: bool| {
            *r.get(t, follow, || {
                made += 1;
                made
            })
        };
        assert_eq!(at(&mut r, 1.0, false), 1);
        assert_eq!(at(&mut r, 1.0 + 0.5 * READOUT_PERIOD_S, false), 1);
        assert_eq!(at(&mut r, 1.0 + 1.5 * READOUT_PERIOD_S, false), 2);
        // Paused: every frame shows the current value.
        assert_eq!(at(&mut r, 1.0 + 1.5 * READOUT_PERIOD_S, true), 3);
        // A clock that went back (a new context) or is not finite refreshes.
        assert_eq!(at(&mut r, 0.0, false), 4);
        assert_eq!(at(&mut r, f64::NAN, false), 5);
    }
}
