//! The boundary's rules: status codes, the thread's last error, and `guard`, which every
//! exported function runs its body under (a panic is caught, an error sets the message).

use std::cell::RefCell;
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

pub const SUNSKY_OK: i32 = 0;
/// A required pointer argument was null.
pub const SUNSKY_ERROR_NULL_POINTER: i32 = -1;
/// A size, stride, format or value is impossible (or not finite).
pub const SUNSKY_ERROR_INVALID_ARGUMENT: i32 = -2;
/// The handle is not a live sunsky handle (destroyed, or never created).
pub const SUNSKY_ERROR_INVALID_HANDLE: i32 = -3;
/// Vulkan could not be set up (no device, validation layer missing, ...).
pub const SUNSKY_ERROR_VULKAN: i32 = -4;
/// A bug in sunsky: a panic was caught at the boundary.
pub const SUNSKY_ERROR_PANIC: i32 = -5;
/// A file could not be read or parsed (the message names it and the field).
pub const SUNSKY_ERROR_IO: i32 = -6;
/// Nothing to return yet (the loop has no estimate yet).
pub const SUNSKY_ERROR_NOT_READY: i32 = -7;
/// Rendering failed on the device.
pub const SUNSKY_ERROR_RENDER: i32 = -8;

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

pub(crate) fn set_error(msg: String) {
    let c = CString::new(msg.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = c);
}

/// An error: its code and the message for `sunsky_last_error`.
pub(crate) struct Fail(pub(crate) i32, pub(crate) String);

pub(crate) fn fail<T>(code: i32, msg: impl Into<String>) -> Result<T, Fail> {
    Err(Fail(code, msg.into()))
}

/// Runs `f` with the boundary's rules: a panic is caught, an error sets the last error.
pub(crate) fn guard(f: impl FnOnce() -> Result<(), Fail>) -> i32 {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => {
            set_error(String::new());
            SUNSKY_OK
        }
        Ok(Err(Fail(code, msg))) => {
            set_error(msg);
            code
        }
        Err(p) => {
            let what = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned());
            set_error(format!("internal error (panic): {}", what.unwrap_or_default()));
            SUNSKY_ERROR_PANIC
        }
    }
}

/// The calling thread's message for its last failed call ("" after a successful one). Valid
/// until the thread's next sunsky call; never null.
#[no_mangle]
pub extern "C" fn sunsky_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}
