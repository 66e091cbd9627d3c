//! Live handles: every handle the library gives out is registered with its kind until it is
//! destroyed, so a destroyed, foreign or wrong-kind handle is refused, not dereferenced.

use crate::status::{fail, Fail, SUNSKY_ERROR_INVALID_HANDLE, SUNSKY_ERROR_NULL_POINTER};
use std::collections::HashMap;
use std::sync::Mutex;

/// What a live handle is: a handle of one kind passed as another is refused.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Kind {
    Context,
    Scene,
    Capture,
    Loop,
}

static LIVE: Mutex<Option<HashMap<usize, Kind>>> = Mutex::new(None);

fn live() -> std::sync::MutexGuard<'static, Option<HashMap<usize, Kind>>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

/// Boxes `v` and registers it as a live handle of `kind`.
pub(crate) fn register<T>(v: T, kind: Kind) -> *mut T {
    let ptr = Box::into_raw(Box::new(v));
    live().get_or_insert_with(HashMap::new).insert(ptr as usize, kind);
    ptr
}

fn check_live<T>(p: *const T, kind: Kind, name: &str) -> Result<(), Fail> {
    if p.is_null() {
        return fail(SUNSKY_ERROR_NULL_POINTER, format!("{name} is null"));
    }
    match live().as_ref().and_then(|m| m.get(&(p as usize)).copied()) {
        Some(k) if k == kind => Ok(()),
        Some(k) => fail(SUNSKY_ERROR_INVALID_HANDLE, format!("{name} is a {k:?} handle, not a {kind:?}")),
        None => fail(SUNSKY_ERROR_INVALID_HANDLE, format!("{name} is not a live sunsky {kind:?} (destroyed?)")),
    }
}

/// The live handle `p` of `kind` (named `name` in errors).
///
/// # Safety
/// Registered addresses are live boxes of their kind's type (unregistered before they drop);
/// the caller does not use one handle from two threads at a time.
pub(crate) unsafe fn handle<'a, T>(p: *mut T, kind: Kind, name: &str) -> Result<&'a mut T, Fail> {
    check_live(p, kind, name)?;
    Ok(&mut *p)
}

/// Unregisters and frees handle `p` of `kind`; null is a no-op.
pub(crate) unsafe fn destroy<T>(p: *mut T, kind: Kind, name: &str) -> Result<(), Fail> {
    if p.is_null() {
        return Ok(());
    }
    check_live(p, kind, name).map_err(|Fail(c, m)| Fail(c, format!("{m} (destroyed twice?)")))?;
    live().as_mut().map(|m| m.remove(&(p as usize)));
    drop(Box::from_raw(p));
    Ok(())
}
