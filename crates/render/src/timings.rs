//! Where photo mode's time goes: wall milliseconds per named phase (`PhaseClock`), collected
//! by every renderer a `RenderConfig::timings` clock is given to and by photo mode's own steps,
//! reported as `Timings` (the photo JSON's `timings`).
//!
//! A GPU phase is measured by waiting for its submission: a timed renderer submits each phase
//! on its own and waits (the G-buffer, the sun map and `s`, each batch's shadow maps and its
//! sky-visibility share, the read-back). lavapipe runs one submission at a time, so this costs
//! only the host's recording overlap (a few ms a frame) and the figures are what a user waits.
//! Names are dotted paths: the scope a phase ran in (`PhaseClock::enter`: `coarse_view`,
//! `sky_candidate.hosek_wilkie_3`) then the phase (`g_buffer`); a phase run twice in one
//! scope adds up.

use serde::ser::SerializeMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The phases measured so far, in the order first seen: (dotted name, ms).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timings(pub Vec<(String, f64)>);

impl Timings {
    /// The ms of `name` (0 where it did not run).
    pub fn get(&self, name: &str) -> f64 {
        self.0.iter().find(|(n, _)| n == name).map_or(0.0, |(_, ms)| *ms)
    }

    /// The sum of every phase whose name starts with `prefix`.
    pub fn sum_prefix(&self, prefix: &str) -> f64 {
        self.0.iter().filter(|(n, _)| n.starts_with(prefix)).map(|(_, ms)| ms).sum()
    }

    /// Adds `ms` to `name` (appended where new).
    pub fn add(&mut self, name: &str, ms: f64) {
        match self.0.iter_mut().find(|(n, _)| n == name) {
            Some((_, t)) => *t += ms,
            None => self.0.push((name.to_string(), ms)),
        }
    }
}

/// One JSON object, phase name to ms (rounded to 0.01 ms), in the order the phases ran.
impl serde::Serialize for Timings {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (name, ms) in &self.0 {
            m.serialize_entry(name, &((ms * 100.0).round() / 100.0))?;
        }
        m.end()
    }
}

#[derive(Default)]
struct ClockState {
    scope: Vec<String>,
    timings: Timings,
}

/// A shared collector of phase timings (cheap to clone: every renderer of a request holds the
/// same one). Equal to itself only, as `TransientPool`.
#[derive(Clone, Default)]
pub struct PhaseClock(Arc<Mutex<ClockState>>);

/// Leaves a scope on drop (`PhaseClock::enter`).
pub struct ScopeGuard(Option<PhaseClock>);

impl Drop for ScopeGuard {
    fn drop(&mut self) {
        if let Some(c) = &self.0 {
            c.state().scope.pop();
        }
    }
}

impl PhaseClock {
    pub fn new() -> PhaseClock {
        PhaseClock::default()
    }

    fn state(&self) -> std::sync::MutexGuard<'_, ClockState> {
        // A panic elsewhere cannot leave the timings half-written: only whole entries are added.
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Adds `ms` to `phase` in the current scope.
    pub fn add(&self, phase: &str, ms: f64) {
        let mut st = self.state();
        let name = st.scope.iter().map(String::as_str).chain(std::iter::once(phase)).collect::<Vec<_>>().join(".");
        st.timings.add(&name, ms);
    }

    /// Phases added until the guard drops are named `scope.phase`.
    pub fn enter(&self, scope: &str) -> ScopeGuard {
        self.state().scope.push(scope.to_string());
        ScopeGuard(Some(self.clone()))
    }

    /// Everything measured so far.
    pub fn timings(&self) -> Timings {
        self.state().timings.clone()
    }
}

impl std::fmt::Debug for PhaseClock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PhaseClock({} phases)", self.state().timings.0.len())
    }
}

impl PartialEq for PhaseClock {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// `f`, its wall time added to `phase` of `clock` when there is one.
pub fn timed<T>(clock: Option<&PhaseClock>, phase: &str, f: impl FnOnce() -> T) -> T {
    let t0 = Instant::now();
    let out = f();
    if let Some(c) = clock {
        c.add(phase, ms_since(t0));
    }
    out
}

/// `clock.enter(scope)` when there is a clock (a guard that does nothing otherwise).
pub fn scoped(clock: Option<&PhaseClock>, scope: &str) -> ScopeGuard {
    match clock {
        Some(c) => c.enter(scope),
        None => ScopeGuard(None),
    }
}

/// Milliseconds since `t0`.
pub fn ms_since(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3
}

/// Marks phase boundaries of one timed sequence: each `lap` adds the time since the last.
pub struct Laps<'a> {
    clock: Option<&'a PhaseClock>,
    last: Instant,
}

impl<'a> Laps<'a> {
    pub fn new(clock: Option<&'a PhaseClock>) -> Self {
        Laps { clock, last: Instant::now() }
    }

    /// Whether anything is measured (a timed renderer splits and waits only then).
    pub fn on(&self) -> bool {
        self.clock.is_some()
    }

    /// Adds the time since the last lap to `phase`.
    pub fn lap(&mut self, phase: &str) {
        let now = Instant::now();
        if let Some(c) = self.clock {
            c.add(phase, (now - self.last).as_secs_f64() * 1e3);
        }
        self.last = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scopes_name_phases_and_repeats_add_up() {
        let c = PhaseClock::new();
        c.add("g_buffer", 1.0);
        {
            let _g = c.enter("coarse_view");
            c.add("g_buffer", 2.0);
            c.add("g_buffer", 0.5);
        }
        c.add("fit", 3.0);
        let t = c.timings();
        assert_eq!(t.0, vec![("g_buffer".into(), 1.0), ("coarse_view.g_buffer".into(), 2.5), ("fit".into(), 3.0)]);
        assert_eq!(t.sum_prefix("coarse_view."), 2.5);
        assert_eq!(serde_json::to_string(&t).unwrap(), r#"{"g_buffer":1.0,"coarse_view.g_buffer":2.5,"fit":3.0}"#);
    }
}
