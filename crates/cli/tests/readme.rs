//! The console examples of README.md and docs/load-and-identify.md, run on the real binary and
//! compared with what the docs print (trycmd), so the docs cannot drift from the code. Blocks
//! marked `console,ignore` (simulated tracking and weighing, which change with the plant) are
//! left out.

#[test]
fn readme_console_examples() {
    // The examples are written from the repository root, as a reader runs them (the only
    // test of this binary, so changing the directory disturbs no other).
    #[allow(clippy::unwrap_used)]
    std::env::set_current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).unwrap();
    trycmd::TestCases::new()
        .register_bin("smarod", std::path::Path::new(env!("CARGO_BIN_EXE_smarod")))
        .case("README.md")
        .case("docs/load-and-identify.md");
}
