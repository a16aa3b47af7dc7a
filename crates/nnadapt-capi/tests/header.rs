//! The committed header is what cbindgen makes from the ABI's source now:
//! a stale include/nnadapt.h fails CI. To refresh it:
//! `NNADAPT_WRITE_HEADER=1 cargo build -p nnadapt-capi`.

#[test]
fn committed_header_is_current() {
    let generated = include_str!(concat!(env!("OUT_DIR"), "/nnadapt.h"));
    let committed = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../include/nnadapt.h")).expect("include/nnadapt.h is committed");
    assert!(
        generated == committed,
        "include/nnadapt.h is stale: run `NNADAPT_WRITE_HEADER=1 cargo build -p nnadapt-capi` and commit it"
    );
}
