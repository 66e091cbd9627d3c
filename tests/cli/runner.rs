//! The one way these tests run the command line: the `sunsky` binary cargo built for this
//! harness, in the repository's root.

pub use sunsky_testkit::*;

/// The `sunsky` binary, run in the repository root.
pub fn sunsky() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_sunsky"));
    c.current_dir(repo());
    // No twin-bake cache unless a test names one (--cache): runs stay independent of each
    // other, and nothing is written to the user's cache directory.
    c.env("SUNSKY_CACHE", "off");
    c
}

/// `sunsky ARGS`: (exit code, stdout, stderr); a panic fails the test whatever the code.
pub fn run(args: &[&str]) -> (i32, String, String) {
    let o = sunsky().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), err)
}

/// Each `(args, needle)` must fail with a non-zero exit, an error naming `needle`, and no panic.
pub fn assert_clear_errors(cases: &[(Vec<&str>, &str)]) {
    for (args, needle) in cases {
        let out = sunsky().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(err.contains(needle), "{args:?}: error should mention {needle}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

/// `sunsky ARGS`: (succeeded, stdout, stderr), no panic.
pub fn try_run(args: &[&str]) -> (bool, String, String) {
    let (code, out, err) = run(args);
    (code == 0, out, err)
}
